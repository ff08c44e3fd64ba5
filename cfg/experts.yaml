# Teacher checkpoint per object for `make distill` (object: path, relative to the repo root or absolute).
# Objects not listed here use the newest runs/teacher/<object>/model_<iter>.pt that `make teacher` wrote, else the
# teacher models/ ships for them (models/manifest.json).
experts: {}
