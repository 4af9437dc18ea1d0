"""``toolkit report``: a static results site (overview, per-sequence pages with the frames, comparisons)."""

from toolkit.report_site.build import CompareSource, ReportSource, build_site, resolve_sources

__all__ = ["CompareSource", "ReportSource", "build_site", "resolve_sources"]
