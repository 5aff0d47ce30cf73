"""Allow ``python -m vibes_ros`` as a synonym of the ``vibes`` command."""

import sys

from vibes_ros.cli.main import main

sys.exit(main())
