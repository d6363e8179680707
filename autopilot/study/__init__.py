"""The paper's study, reproduced and scaled: ``quad-study roa | toss | drift | cost``.

* :mod:`.trials`: one trial (a :class:`~autopilot.sitl.headless.FlightCase` with its grid point), its seed and id;
* :mod:`.execution`: running trials here, on a process pool or on a Dask cluster, resumably;
* :mod:`.store`: the append-only store of finished trials (resume);
* :mod:`.roa`, :mod:`.toss`, :mod:`.drift`, :mod:`.cost`: the studies (plan, summary, report sections);
* :mod:`.report`: report.md, results.csv, summary.json and the provenance every study writes;
* :mod:`.cli`: the ``quad-study`` command.
"""
