"""Benchmark scripts (run each as `python benchmarks/NAME.py`); a package so tests can import their variants."""

from pathlib import Path


def write_table(text: str, out: str | Path) -> None:
    """Print a benchmark's Markdown table and save it to `out` (benchmarks/results/NAME.md)."""
    print("\n" + text)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")
