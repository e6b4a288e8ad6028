"""Tuned configs for the ideal plant (eq. 1), beside the paper's.

``baxter-exp1-tuned``: Experiment I with the network that has ``θ`` as its first
column of ``Y`` (``baxter-position``), stronger ``K_s`` and a slow adaptation
gain. What each change buys is measured in
``studies/ideal_plant/records/2026-12-15-cpu-2core/baxter-exp1-ideal-oracle/``.

``baxter-exp2-tuned``: Experiment II with the same network and ``K_s``, the
paper's plain adaptation law (``P = 0.005`` as in ``baxter-exp2``); the gain
study is
``studies/ideal_plant/records/2026-12-15-cpu-2core/sweep-baxter-exp2-tuned-P/``.
"""

from __future__ import annotations

from nacjax.experiments.paper import (
    IDEAL_BAXTER_DEVIATIONS,
    BaxterExp1Ideal,
    BaxterExp2Ideal,
)
from nacjax.scenario.scenario import variant

EXP1_TUNED_DEVIATIONS = {
    **IDEAL_BAXTER_DEVIATIONS,
    "controller.network": (
        "baxter-position: the paper's network with θ itself as the first column of Y "
        "(position_feature), trained on the same data. The plant's inverse is θ plus a "
        "dynamics part of a few hundredths of a radian; the paper's layers must rebuild θ "
        "through tanh units, and with the shipped baxter network the adaptive controller "
        "is worse than PD on 6 of 7 joints while the exact inverse model with the same "
        "gains is better on 5 (studies/ideal_plant/records/2026-12-15-cpu-2core/baxter-exp1-ideal-oracle/)"
    ),
    "controller.ks": (
        "0.1 on every joint, not the paper's (0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01): with "
        "K_s = 0.01 even the exact inverse model (studies/ideal_plant/records/2026-12-15-cpu-2core/baxter-exp1-ideal-oracle/) is worse "
        "than PD on e0 and equal on w1"
    ),
    "law.P, law.modifications, law.sigma": (
        "P = 1e-5 with sigma-modification (sigma = 0.05): on exp1 the network is already "
        "close to the exact model and there is nothing for â to learn; larger P only adds "
        "drift (mean improvement over PD 45.7 % at 1e-5, 37 % at 1e-4, 6 % at 1e-3, "
        "-43 % at 5e-3; README)"
    ),
}


BaxterExp1Tuned = variant(
    BaxterExp1Ideal,
    "baxter-exp1-tuned",
    {
        "controller.network": "baxter-position",
        "controller.ks": (0.1,),
        "law.P": 1e-5,
        "law.modifications": "sigma",
        "law.sigma": 0.05,
    },
    "``baxter-exp1-ideal`` with the position-feature network and gains tuned for it.",
)


EXP2_TUNED_DEVIATIONS = {
    **IDEAL_BAXTER_DEVIATIONS,
    "controller.network": EXP1_TUNED_DEVIATIONS["controller.network"],
    "controller.ks": "0.1 on every joint, as baxter-exp1-tuned",
}


BaxterExp2Tuned = variant(
    BaxterExp2Ideal,
    "baxter-exp2-tuned",
    {"controller.network": "baxter-position", "controller.ks": (0.1,)},
    "``baxter-exp2-ideal`` with the position-feature network and ``K_s = 0.1``.",
)
