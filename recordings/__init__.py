"""Real-world recording formats, read and written.

TUM RGB-D folders, video files, navdata CSV and MAVLink telemetry logs. Readers return
:mod:`algorithms.types` records and convert units and conventions once, at the edge; every format
error names the file, the line or field and the expected form.
"""
