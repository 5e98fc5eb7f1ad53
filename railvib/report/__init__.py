"""``railvib report``: the campaign report a consultant hands to a client, one self-contained HTML
file (and a PDF printed by headless Chromium).

- :mod:`railvib.report.build` collects the numbers of a bag or a folder of bags through the core
  (``railvib analyze``'s bag analysis, ``bag_info`` for completeness, the recorded
  ``/railvib/passages`` and ``/railvib/alarms``), the figures through :mod:`railvib.plots`;
- :mod:`railvib.report.html` renders them (images inline as ``data:`` URIs, CSS inline, no script);
- :mod:`railvib.report.pdf` prints the HTML through headless Chromium;
- :mod:`railvib.cli.report` is the command line.
"""
