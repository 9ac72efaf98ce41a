"""orch results: one run's evaluations, episodes and run row in Parquet, written atomically and read back as Arrow.

`results.open(DIR)` reads a results folder; `results.summary` and `results.plots` aggregate and draw it, per
variant (`results.variants`); `results.report.write_report` writes the Markdown report with the paper's claims.
"""

from importlib import import_module

_WHERE = {
    "ResultsError": "results.errors",
    "RunExists": "results.errors",
    "ResultSet": "results.reader",
    "open": "results.reader",
    "SCHEMA_VERSION": "results.schema",
    "SCHEMAS": "results.schema",
    "TABLES": "results.schema",
    "build_table": "results.schema",
    "completed_run_ids": "results.writer",
    "run_exists": "results.writer",
    "write_atomically": "results.writer",
    "write_parquet_atomically": "results.writer",
    "write_run": "results.writer",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> object:
    """Each name from its module on first use: every orch process imports this package, and the reader's
    DuckDB takes 0.1 s to import where only the launch and `orch results` read results."""
    if name not in _WHERE:
        raise AttributeError(f"module 'results' has no attribute {name!r}")
    value = getattr(import_module(_WHERE[name]), "open_results" if name == "open" else name)
    globals()[name] = value
    return value
