"""Markdown tables and the number formats every study report uses.

    from vista.study.tables import markdown_table, pm, interval
    markdown_table(["method", "PSNR"], [["vista", pm((21.0, 0.8), 2)]])
"""

from __future__ import annotations


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub markdown table (cells are str()-ed; | inside a cell is escaped)."""
    def cell(value) -> str:
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"rows: expected {len(header)} cells per row, got {len(row)}: {row!r}")
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


def pm(value: tuple[float, float] | None, digits: int) -> str:
    """"mean ± std", or "n/a" for None."""
    return "n/a" if value is None else f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"


def interval(difference, digits: int) -> str:
    """"+0.61 [-0.42, +1.64]" for an Interval (mean and bounds), "+0.61 [n/a]" without bounds."""
    if difference is None:
        return "n/a"
    if difference.low is None:
        return f"{difference.mean:+.{digits}f} [n/a]"
    return f"{difference.mean:+.{digits}f} [{difference.low:+.{digits}f}, {difference.high:+.{digits}f}]"
