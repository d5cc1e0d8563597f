"""Domain randomization on a ``mujoco.batch.Batch``: per-simulation model parameters, drawn at reset.

Each term of :class:`lorm.envs.config.RandomizationConfig` that is on becomes a per-simulation model
field with ``Batch.expand`` (MuJoCo's own per-simulation parameters, no model copies):

====================  ==================================================  ============================
term                  fields written (simulation i's row)                 draw
====================  ==================================================  ============================
mass_scale            body_mass, body_inertia (× the same factor), then   one factor per link
                      ``set_const`` so derived masses follow
friction              geom_friction[:, 0] of every geom (a contact takes  one value per episode
                      the larger of its two geoms': both get the value)
kp_scale              actuator_gainprm[:, 0] (kp), actuator_biasprm[:, 1]  one factor per servo
                      (-kp)
damping_scale         dof_damping of the 20 joints                        one factor per joint
frictionloss_scale    dof_frictionloss of the 20 joints                   one factor per joint
terrains              geom_contype / geom_conaffinity: 0 for the geoms    one terrain per episode
                      of the other terrains                               (terrain_weights; the
                                                                          curriculum: the first
                                                                          one, with odds 1 - s)
latency_max           (not a model field) the step's first U(0, max)      substeps, per episode
                      substeps keep the previous targets
====================  ==================================================  ============================

Factors are uniform in their range. Every draw uses the simulation's own generator, so a batch and a
single env with the same seed draw the same robot.
"""

from __future__ import annotations

import numpy as np

from lorm.envs.config import RandomizationConfig


class DomainRandomizer:
    """Writes the randomized model parameters of the simulations being reset."""

    def __init__(
        self,
        batch,
        model,
        config: RandomizationConfig,
        joint_dofs: np.ndarray,
        terrain_geoms: list[np.ndarray],
        substeps: int,
    ):
        self.batch, self.config, self.substeps = batch, config, substeps
        self.joint_dofs = joint_dofs
        self.terrain_geoms = terrain_geoms
        terms = config.model_terms
        self.base = {}
        self.fields = {}

        def expand(name):
            self.base[name] = np.array(getattr(model, name), dtype=np.float64, copy=True)
            self.fields[name] = batch.expand(name)

        if "mass_scale" in terms:
            expand("body_mass")
            expand("body_inertia")
        if "friction" in terms:
            expand("geom_friction")
        if "kp_scale" in terms:
            expand("actuator_gainprm")
            expand("actuator_biasprm")
        if "damping_scale" in terms:
            expand("dof_damping")
        if "frictionloss_scale" in terms:
            expand("dof_frictionloss")
        if len(terrain_geoms) > 1:
            expand("geom_contype")
            expand("geom_conaffinity")
        self.all_terrain_geoms = (
            np.concatenate(terrain_geoms) if terrain_geoms else np.zeros(0, np.int64)
        )

    def _terrain(self, rng) -> int:
        """One episode's terrain index: equal odds, or ``terrain_weights``' proportions."""
        weights = self.config.terrain_weights
        if not weights:
            return int(rng.integers(len(self.terrain_geoms)))
        cumulative = np.cumsum(weights)
        return int(np.searchsorted(cumulative, rng.uniform() * cumulative[-1], side="right"))

    def draw(
        self, ids: np.ndarray, rngs: list, strength: float = 1.0, latency_strength=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Randomize simulations ``ids``; returns their terrain index and latency [substeps].
        ``strength`` in [0, 1] (the curriculum) narrows every range toward the model's value;
        ``latency_strength`` (None: ``strength``) scales the action latency (the sensor model's
        curriculum, ``RandomizationConfig.sensor_ramp``)."""
        cfg, f = self.config, self.fields
        late = strength if latency_strength is None else latency_strength

        def scaled(r):  # a (low, high) factor range narrowed toward 1
            return (1.0 + strength * (r[0] - 1.0), 1.0 + strength * (r[1] - 1.0))

        if strength < 1.0 or late < 1.0:
            import dataclasses

            cfg = dataclasses.replace(
                cfg, **{n: scaled(getattr(cfg, n)) for n in cfg.model_terms},
                latency_max=late * cfg.latency_max, latency_min=late * cfg.latency_min,
            )  # fmt: skip
        terrain = np.zeros(len(ids), dtype=np.int64)
        latency = np.zeros(len(ids), dtype=np.int64)
        mass_changed = False
        for j, i in enumerate(ids):
            rng = rngs[i]
            if "body_mass" in f:
                scale = rng.uniform(*cfg.mass_scale, size=len(self.base["body_mass"]))
                f["body_mass"][i] = self.base["body_mass"] * scale
                f["body_inertia"][i] = self.base["body_inertia"] * scale[:, None]
                mass_changed = True
            if "geom_friction" in f:
                fr = self.base["geom_friction"].copy()
                fr[:, 0] = rng.uniform(*cfg.friction)
                f["geom_friction"][i] = fr
            if "actuator_gainprm" in f:
                scale = rng.uniform(*cfg.kp_scale, size=self.base["actuator_gainprm"].shape[0])
                gain = self.base["actuator_gainprm"].copy()
                bias = self.base["actuator_biasprm"].copy()
                gain[:, 0] *= scale
                bias[:, 1] *= scale
                f["actuator_gainprm"][i], f["actuator_biasprm"][i] = gain, bias
            for name, rng_range in (
                ("dof_damping", cfg.damping_scale),
                ("dof_frictionloss", cfg.frictionloss_scale),
            ):
                if name in f:
                    values = self.base[name].copy()
                    values[self.joint_dofs] *= rng.uniform(*rng_range, size=len(self.joint_dofs))
                    f[name][i] = values
            if "geom_contype" in f:
                k = self._terrain(rng)
                if strength < 1.0 and rng.uniform() >= strength:
                    k = 0  # the curriculum's first ground
                contype = self.base["geom_contype"].copy()
                conaff = self.base["geom_conaffinity"].copy()
                off = np.setdiff1d(self.all_terrain_geoms, self.terrain_geoms[k])
                contype[off], conaff[off] = 0, 0
                f["geom_contype"][i], f["geom_conaffinity"][i] = contype, conaff
                terrain[j] = k
            if cfg.latency_max > 0:
                low = int(round(cfg.latency_min * self.substeps))  # 0: the draw it always was
                latency[j] = int(rng.integers(low, int(round(cfg.latency_max * self.substeps)) + 1))
        if mass_changed:
            self.batch.set_const(ids)
        return terrain, latency
