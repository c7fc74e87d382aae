-- A fleet's report from radd's JSON lines, in DuckDB: one row per log, its alerts, and
-- both as Parquet for whatever reads the fleet's data next.
--   duckdb -c ".read examples/fleet/fleet-report.sql"    (where out/ is)
CREATE OR REPLACE TABLE records AS
  SELECT * FROM read_json_auto('out/*.jsonl', format = 'newline_delimited',
                               union_by_name = true);

CREATE OR REPLACE TABLE logs AS
  SELECT file, vehicle, duration, "rows", len(alerts) AS alerts, exit, error
  FROM records WHERE type = 'log';

-- Each alert once: as it cleared, or open when its log ended.
CREATE OR REPLACE TABLE alerts AS
  SELECT file, severity, start, "end", onset, array_to_string(summary, '; ') AS summary
  FROM records WHERE type = 'alert' AND state IN ('cleared', 'open');

COPY logs TO 'out/logs.parquet' (FORMAT parquet);
COPY alerts TO 'out/alerts.parquet' (FORMAT parquet);

SELECT vehicle, count(*) AS logs, sum(alerts) AS alerts,
       count(*) FILTER (WHERE exit = 2) AS unreadable,
       round(sum(duration) / 3600, 2) AS flight_hours
FROM logs GROUP BY vehicle ORDER BY vehicle;
