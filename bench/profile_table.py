"""One line of bench/profile.sh: a game's perf samples grouped by part of the step.

Usage: perf report --no-children --sort symbol --stdio | profile_table.py GAME
"""

import re
import sys

# First match wins; the order puts the specific parts before the step itself.
PARTS = [
    ("eq. 8 rotation", ("libm::", "path_offset", "path_rotation")),
    ("observations", ("observation::", "closest_surface_point")),
    ("evader strategy", ("evader::", "EvaderStrategy")),
    ("motion and obstacle sweeps", ("move_agent", "slide_and_clamp", "first_hit", "geometry::Obstacle", "clamp_to_unit_disk")),
    ("resets", ("placement::", "State<S>>::reset", "state::")),
    ("step (own code)", ("dynamics::step",)),
]


def main() -> None:
    game = sys.argv[1]
    shares = dict.fromkeys([p for p, _ in PARTS] + ["other (benchmark loop, libc)"], 0.0)
    for line in sys.stdin:
        m = re.match(r"\s+([0-9.]+)%\s+\[\.\]\s+(.*)", line)
        if not m:
            continue
        share, symbol = float(m.group(1)), m.group(2)
        part = next((p for p, keys in PARTS if any(k in symbol for k in keys)), "other (benchmark loop, libc)")
        shares[part] += share
    print(f"{game}: " + ", ".join(f"{p} {s:.0f}%" for p, s in shares.items()))


if __name__ == "__main__":
    main()
