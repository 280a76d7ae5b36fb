"""The sliding block of validation/sliding_block.py: accelerations on each bed and the
front/back-wall deceleration, against their analytic values; prints JSON.

    python benchmarks/wall_friction.py
"""

from __future__ import annotations

import json

from validation.sliding_block import measure

if __name__ == "__main__":
    print(json.dumps({"benchmark": "sliding block (wall conditions, front/back friction)", **measure()}, indent=2))
