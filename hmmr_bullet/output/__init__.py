"""What a run leaves behind: result files written atomically (CSV, JSON, the report set),
figures (matplotlib, Agg backend) and the text of REPORT.md."""
