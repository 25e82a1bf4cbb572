import sys

from facesynth.cli.app import main

sys.exit(main())
