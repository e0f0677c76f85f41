"""The presentation layer: PDF reports and output tables.

- :mod:`pipeline.report.pdf` — :func:`~pipeline.report.pdf.build_report`, one PDF per session
  or study (summary page, data quality, one :class:`~pipeline.report.pdf.Section` per analysis;
  byte-stable), laid out by :mod:`pipeline.report.layout` (blocks flowed onto A4 pages);
- :mod:`pipeline.report.quality` — the data-quality rows from the stages' summaries;
- :mod:`pipeline.report.index` — the output index ``OUT/README.md`` written by every run;
- :mod:`pipeline.report.tables` — column schemas of the output tables (``schemas/tables``),
  :func:`~pipeline.report.tables.validate_table` and :func:`~pipeline.report.tables.write_table`.
"""
