"""The paper's section 5 on the 2-link arm: Figures 5 and 6 for κ = 1, 5, 10, and Figure 1."""

from isstrack_pin import run_paper, save_figure
from isstrack_pin.plots.figures import plot_dissipation_map, plot_kappa_study
from isstrack_pin.studies.paper import figure1_data, figure1_rate

for number, delta in ((5, (0.0, 0.0)), (6, (1.0, 1.0))):
    results = {k: run_paper(k, delta) for k in (1.0, 5.0, 10.0)}
    for k, r in results.items():
        jumps = f"{r.n_jumps} jump" + ("" if r.n_jumps == 1 else "s")
        print(f"figure {number}, κ = {k:g}: {jumps}, W {r.W[0]:.3g} → {r.W[-1]:.3g}")
    save_figure(plot_kappa_study(results, title=f"Figure {number}"), f"figure{number}.png")
alphas, kps, rate = figure1_data()
save_figure(
    plot_dissipation_map(alphas, kps, rate, K_d=10.0, marker=(0.1, 6.0, figure1_rate())),
    "figure1.png",
)
print(f"dissipation rate at α = 0.1, K_p = 6, K_d = 10: {figure1_rate():.4f}")
