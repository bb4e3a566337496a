"""Plots the scaling table printed by `quadswarm bench --scaling ...` (Markdown on stdin or a
file): real-time factor and wall time per vehicle-second against the vehicle count.

    quadswarm bench --scaling 3,10,50,200,1000 --duration-s 60 > scaling.md
    python3 benches/plot_scaling.py scaling.md docs/scaling.png
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def rows(text):
    out = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 5 and cells[0].isdigit():
            out.append((int(cells[0]), float(cells[3]), float(cells[4])))
    return out


def main():
    src, dst = sys.argv[1], sys.argv[2]
    data = rows(open(src).read())
    n = [r[0] for r in data]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.loglog(n, [r[1] for r in data], "o-")
    a.axhline(1.0, color="grey", ls="--", lw=0.8)
    a.set_xlabel("vehicles")
    a.set_ylabel("real-time factor")
    a.set_title("speed (full stack, 2 cores)")
    a.grid(True, which="both", alpha=0.3)
    b.semilogx(n, [r[2] for r in data], "o-", color="C1")
    b.set_ylim(bottom=0)
    b.set_xlabel("vehicles")
    b.set_ylabel("wall time per vehicle-second [us]")
    b.set_title("cost per vehicle")
    b.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(dst, dpi=110)


if __name__ == "__main__":
    main()
