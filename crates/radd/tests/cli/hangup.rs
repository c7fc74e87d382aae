//! The terminal going away under the TUI (an SSH session dropping, a tmux pane killed):
//! radd must end, not stay behind spinning a core with nobody to draw for.
#![cfg(unix)]

use std::fs::File;
use std::io::Read;
use std::os::fd::AsFd;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use nix::fcntl::{FcntlArg, FdFlag, fcntl};
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::pty::{Winsize, openpty};

use crate::common;

/// Runs radd on the slave side of a fresh pseudo-terminal of 80×24 and waits until it has
/// drawn; returns the child and the master side.
fn radd_on_a_pty(args: &[&str]) -> (Child, File) {
    let size = Winsize {
        ws_row: 24,
        ws_col: 80,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    let pty = openpty(&size, None).expect("a pseudo-terminal");
    // openpty's descriptors are inherited by every child: other tests' radd processes,
    // started meanwhile, would hold this terminal open after the test closes it.
    for fd in [&pty.master, &pty.slave] {
        fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC)).expect("close-on-exec");
    }
    let slave = File::from(pty.slave);
    // The pty is not made the child's controlling terminal, so closing it sends no SIGHUP:
    // radd has to notice the hang-up on its input by itself.
    let child = crate::radd()
        .args(args)
        .env("TERM", "xterm-256color")
        .stdin(Stdio::from(slave.try_clone().expect("dup")))
        .stdout(Stdio::from(slave.try_clone().expect("dup")))
        .stderr(Stdio::from(slave))
        .spawn()
        .expect("radd starts");
    let mut master = File::from(pty.master);
    let mut seen = Vec::new();
    let t0 = Instant::now();
    // The alternate screen, then a second of drawing.
    while t0.elapsed() < Duration::from_secs(20) {
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        if poll(&mut fds, PollTimeout::from(100u16)).unwrap_or(0) > 0 {
            let mut buf = [0u8; 4096];
            match master.read(&mut buf) {
                Ok(n) if n > 0 => seen.extend_from_slice(&buf[..n]),
                _ => break,
            }
        }
        let drawn = seen.windows(8).any(|w| w == b"\x1b[?1049h");
        if drawn && t0.elapsed() > Duration::from_secs(1) {
            break;
        }
    }
    assert!(
        seen.windows(8).any(|w| w == b"\x1b[?1049h"),
        "radd {args:?} never opened the screen; it wrote:\n{}",
        String::from_utf8_lossy(&seen)
    );
    (child, master)
}

fn ends_soon(mut child: Child, what: &str) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "{what}: radd ended with {status}");
            return;
        }
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: radd was still running 10 s after its terminal went away");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn tail_ends_when_its_terminal_hangs_up() {
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let path = fixture.to_string_lossy();
    // `tail` follows the file: without the hang-up it would wait for more rows forever.
    let (child, master) = radd_on_a_pty(&["tail", &path]);
    drop(master);
    ends_soon(child, "tail");
}

#[test]
fn view_ends_when_its_terminal_hangs_up() {
    let fixture = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let path = fixture.to_string_lossy();
    let (child, master) = radd_on_a_pty(&["view", &path]);
    drop(master);
    ends_soon(child, "view");
}
