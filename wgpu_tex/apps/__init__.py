"""The applications built on the library: the command line (``cli``), the desktop viewer
(``window`` + ``viewer_state``), turntables, exports and batch rendering."""
