# A fleet's logs judged as a Kubernetes Indexed Job: pod i judges the i-th log of the
# list in the ConfigMap `radd-logs`, reading logs from and writing JSON lines to the
# volume `flight-logs` (a PersistentVolumeClaim both the uploader and the report read).
# Set `completions` to the number of logs; `parallelism` is how many run at once.
# Gather with examples/fleet/fleet-report.sql over /logs/out/*.jsonl.
apiVersion: batch/v1
kind: Job
metadata:
  name: radd-check-fleet
spec:
  completionMode: Indexed
  completions: 100
  parallelism: 8
  backoffLimit: 10
  podFailurePolicy:
    rules:
      # exit 2: the log cannot be read; running it again will not help.
      - action: FailJob
        onExitCodes:
          containerName: radd
          operator: In
          values: [2]
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: radd
          image: ghcr.io/your-org/radd:latest
          command: ["/bin/sh", "-c"]
          args:
            - |
              log=$(sed -n "$((JOB_COMPLETION_INDEX + 1))p" /config/logs.txt)
              mkdir -p /logs/out
              radd check --per-log "/logs/$log" --format jsonl --alerts-only \
                > "/logs/out/$JOB_COMPLETION_INDEX.jsonl"
              status=$?
              # An alert (exit 1) is a result, not a failure of the pod.
              [ "$status" -le 1 ] || exit "$status"
          resources:
            requests: { cpu: "1", memory: "64Mi" }
            limits: { memory: "256Mi" }
          volumeMounts:
            - { name: flight-logs, mountPath: /logs }
            - { name: log-list, mountPath: /config }
      volumes:
        - name: flight-logs
          persistentVolumeClaim: { claimName: flight-logs }
        - name: log-list
          configMap: { name: radd-logs }
