"""meshbake's command-line front end (installed as the ``meshbake_cli`` package).

It parses arguments and calls the library; no algorithm lives here.
"""
