import sys

from rescue_vslam.app.cli import main

sys.exit(main())
