"""The whole mission in the twin (``opencsi demo``): survey -> convert -> preprocess -> localize -> report.

It chains the library's stages (acquisition, formats, preprocessing, experiments) and writes their report;
it is the top of the library: nothing below imports it, only the commands do.
"""
