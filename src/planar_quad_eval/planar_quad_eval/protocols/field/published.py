"""The field's published numbers that ``field_eval`` puts beside its own: ASAP's Table 2 (PPO,
Kwak & Hwang, AAAI 2026, arXiv 2601.18479; 10 seeds x 10 episodes, std over all 100 episodes)
and the best published smoothness per task. Source: shared/SMOOTHING_BENCHMARKS.md. No rclpy.

>>> ASAP_PPO["Hopper-v5"]["ppo"]
(2902.0, 929.0, 1.709, 0.524)
"""

from __future__ import annotations

#: ASAP Table 2 (PPO): task -> method -> (return mean, return std, Sm mean, Sm std); methods named
#: as the trainer's method table names them.
ASAP_PPO: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "LunarLander-v3": {
        "ppo": (172.8, 100.2, 0.309, 0.071),
        "ppo_caps": (187.1, 104.0, 0.246, 0.054),
        "ppo_l2c2": (197.6, 95.5, 0.292, 0.069),
        "ppo_gradcaps": (188.0, 105.6, 0.298, 0.070),
        "ppo_asap": (200.7, 105.6, 0.221, 0.061),
    },
    "Pendulum-v1": {
        "ppo": (-169.4, 93.4, 0.383, 0.102),
        "ppo_caps": (-238.2, 172.6, 0.323, 0.105),
        "ppo_l2c2": (-203.0, 164.7, 0.387, 0.094),
        "ppo_gradcaps": (-199.1, 161.4, 0.336, 0.119),
        "ppo_asap": (-178.6, 100.8, 0.318, 0.119),
    },
    "Reacher-v5": {
        "ppo": (-5.67, 2.12, 0.034, 0.015),
        "ppo_caps": (-5.20, 1.83, 0.028, 0.014),
        "ppo_l2c2": (-4.67, 1.93, 0.039, 0.015),
        "ppo_gradcaps": (-5.48, 2.16, 0.031, 0.015),
        "ppo_asap": (-5.44, 1.99, 0.028, 0.013),
    },
    "Ant-v5": {
        "ppo": (1434.0, 634.0, 1.497, 0.391),
        "ppo_caps": (2185.0, 837.0, 1.259, 0.253),
        "ppo_l2c2": (1393.0, 749.0, 1.459, 0.425),
        "ppo_gradcaps": (2419.0, 804.0, 1.121, 0.172),
        "ppo_asap": (2574.0, 814.0, 1.092, 0.215),
    },
    "Hopper-v5": {
        "ppo": (2902.0, 929.0, 1.709, 0.524),
        "ppo_caps": (2362.0, 981.0, 0.281, 0.057),
        "ppo_l2c2": (2345.0, 1048.0, 1.344, 0.631),
        "ppo_gradcaps": (2737.0, 901.0, 0.193, 0.034),
        "ppo_asap": (2691.0, 1004.0, 0.179, 0.034),
    },
    "Walker2d-v5": {
        "ppo": (2654.0, 1127.0, 1.764, 0.511),
        "ppo_caps": (2179.0, 1154.0, 0.565, 0.111),
        "ppo_l2c2": (2014.0, 1102.0, 1.686, 0.604),
        "ppo_gradcaps": (1967.0, 1189.0, 0.342, 0.082),
        "ppo_asap": (3128.0, 1045.0, 0.345, 0.094),
    },
}
#: The lowest Sm in any of the six ASAP/PAVE/DAMPER tables, with its source.
BEST_PUBLISHED_SM: dict[str, tuple[float, str]] = {
    "Hopper-v5": (0.179, "ASAP, PPO (ASAP Table 2)"),
    "Walker2d-v5": (0.268, "DAMPER, SAC"),
    "LunarLander-v3": (0.102, "DAMPER, SAC"),
    "Pendulum-v1": (0.290, "PAVE, SAC"),
}
