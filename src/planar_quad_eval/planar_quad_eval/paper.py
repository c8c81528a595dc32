"""Every number the paper reports, in one place (``shared/paper``, Sec. III-IV, Tables II-IV).

The protocols and reports compare against these and nothing else; a figure the paper does not
print (a family's other eigenvalues, S, G, x0) is not here but chosen, and labelled, where it
is used.
"""

from __future__ import annotations

from typing import Final

#: The smoother's beta as the paper's equation states it ("a fixed beta = 0.85"): the weight on
#: the new raw value in ``u_app_t = (1 - beta) u_app_{t-1} + beta u_raw_t``.
BETA: Final = 0.85
#: The two readings of that 0.85, as the beta of the Eq.: ``stated`` (0.85 on the new value)
#: and ``retention`` (0.85 on the previous applied value, so beta = 0.15). The paper's CI-2 and
#: CI-3 figures fit the second (docs/reproduction.md).
BETA_READINGS: Final = {"stated": BETA, "retention": round(1.0 - BETA, 12)}
#: The filter start the Eq. states: ``u_app_0 = u_raw_0`` ("raw"); "zero" is ``u_app_{-1} = 0``.
FILTER_START: Final = "raw"

# --- protocol (Sec. IV) -----------------------------------------------------------------
#: CI-1/CI-2: horizon T and Monte Carlo rollouts; CI-1's shear sweep: 21 alphas in [0, 10].
SYNTHETIC_HORIZON: Final = 80
SYNTHETIC_ROLLOUTS: Final = 512
CI1_ALPHA_COUNT: Final = 21
CI1_ALPHA_MAX: Final = 10.0
#: CI-1's fixed spectral radius.
CI1_RHO: Final = 0.93
#: CI-3: disturbance levels, seeds, rollouts per seed, horizon.
CI3_NOISE_LEVELS: Final = (0.0, 0.05, 0.10, 0.20)
CI3_SEEDS: Final = 3
CI3_ROLLOUTS: Final = 48
CI3_HORIZON: Final = 80

# --- Table II: CI-1 and CI-2 ------------------------------------------------------------
CI1_CORR_TRACE: Final = 0.970
CI1_CORR_TRACE_CI: Final = (0.958, 0.985)
CI1_CORR_GPEAK: Final = 0.996
#: Printed as [0.993, 1.000): the upper end is open.
CI1_CORR_GPEAK_CI: Final = (0.993, 1.0)
#: CI-2, white -> filtered.
CI2_ACTION_VAR: Final = (0.0399, 0.00317)
CI2_ACTION_VAR_REDUCTION_PCT: Final = 92.0
CI2_TRACE_SIGMA_X: Final = (15.85, 12.39)
CI2_TRACE_SIGMA_X_REDUCTION_PCT: Final = 21.8
CI2_J_PEAK: Final = (7.42, 5.56)
CI2_G_PEAK: Final = (5.55, 5.55)

# --- CI-3 (Fig. 4 and Table IV) -----------------------------------------------------------
#: Aggregate reductions per noise level: (action variance %, covariance %).
CI3_REDUCTIONS: Final = {0.05: (49.49, 4.29), 0.10: (76.00, 14.84), 0.20: (87.67, 37.47)}
#: Their standard deviations across seeds: (action variance, covariance).
CI3_REDUCTIONS_STD: Final = {0.05: (2.28, 0.48), 0.10: (1.25, 0.78), 0.20: (0.38, 0.98)}
#: Table IV (noise 0.20): scenario -> (G_peak, action %, +-, covariance %, +-).
TABLE4: Final = {
    "NH": (9.84, 89.77, 0.34, 52.55, 0.64),
    "HP": (9.65, 86.51, 0.92, 25.84, 0.75),
    "AP": (10.13, 89.23, 0.55, 48.18, 2.69),
    "PM": (7.51, 85.16, 0.27, 23.30, 1.55),
    "Agg.": (9.28, 87.67, 0.38, 37.47, 0.98),
}
#: The noise level of Table IV.
TABLE4_NOISE: Final = 0.20
