import sys

from facesynth.cli import main

sys.exit(main())
