"""``python -m raster`` is the ``raster`` command line."""

from .cli import main

raise SystemExit(main())
