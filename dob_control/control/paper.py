"""
The source paper's published figures, written once (docs/reference.md §9 names the paper).

Every module that needs one of these numbers imports it from here instead of writing the
literal, so that a figure read differently from the paper changes in one place. Each name
carries its unit (``_S`` seconds, ``_HZ`` hertz, ``_M_S`` m/s, ``_KG``, ``_NS_M`` N s/m,
``_N_M`` N/m) and the comment above it the section of docs/reference.md it comes from.

Figures that are the project's own (the emulator's masses, the poses, the sweep grid, the
safety limits) are not here: they live with the code they belong to.
"""
from __future__ import annotations

# --- §1 the plant ---------------------------------------------------------------------------

INNER_KP_NS_M = 2000.0
"""Proportional gain kp of the robot's inner PI velocity controller ``Rc``, N s/m (§1)."""
INNER_KI_N_M = 40000.0
"""Integral gain ki of the inner PI velocity controller, N/m (§1)."""
DELAY_S = 0.003
"""Delay Td between the external interface and the inner controller, s (§1)."""
RATE_HZ = 500.0
"""Rate of the position interface, Hz (period 2 ms; §1.1)."""

RD_NUM = (0.01125, 0.3656, 112.5)
"""Numerator of the paper's identified two-mass ``Rd(s)``, highest power of ``s`` first (§1)."""
RD_DEN = (1.0, 35.0, 1.258e4, 1.063e5)
"""Denominator of the paper's identified ``Rd(s)`` (monic), highest power first (§1)."""

# The two-mass figures of §1's table: the paper's Rd decomposed (`plant.TwoMass.from_tf`).
M1_KG = 88.889
"""Motor-side mass M1, kg (§1)."""
B1_NS_M = 222.42
"""Motor-side damping B1, N s/m (§1)."""
M2_KG = 22.231
"""Link-side mass M2, kg (§1)."""
B2_NS_M = 722.47
"""Link-side damping B2, N s/m (§1)."""
K_N_M = 2.2231e5
"""Spring stiffness k between the two masses, N/m (§1)."""

# --- §2 the nominal models ------------------------------------------------------------------

REDUCED_KPN_NS_M = INNER_KP_NS_M
"""Reduced model's nominal PI gain kpn, N s/m: ``Rcn = Rc`` (§2)."""
REDUCED_KIN_N_M = INNER_KI_N_M
"""Reduced model's nominal PI gain kin, N/m: ``Rcn = Rc`` (§2)."""
REDUCED_MRN_KG = 50.0
"""Mass Mrn of the paper's fitted reduced model ``Rdn = 1/(50 s + 750)``, kg (§2)."""
REDUCED_BRN_NS_M = 750.0
"""Damping Brn of the fitted reduced model, N s/m (§2)."""

TAU_N_S = REDUCED_BRN_NS_M / REDUCED_KIN_N_M
"""The proposed model's ``tau_n = Brn / kin = 750 / 40000 = 0.01875`` s (§2).

The paper prints it rounded as 0.0187 s for its small-gain check (§2.2); the project uses
the unrounded value everywhere (controller default, ``dob-analyze report`` and
``identify``)."""
TAU_N_USABLE_S = (0.0163, 0.0300)
"""Usable ``tau_n`` band stated by the method, s: cut-off ``1/(2 pi tau_n)`` from 9.8 Hz down
to 5.3 Hz (§2). Given, not derived."""

EXPERIMENT_KPN_NS_M = 100.0
"""The experiments' reduced model: kpn, N s/m (§2, ``config/dob_reduced.yaml``)."""
EXPERIMENT_KIN_N_M = 400.0
"""The experiments' reduced model: kin, N/m (§2)."""
EXPERIMENT_MRN_KG = 2.5
"""The experiments' reduced model: Mrn, kg (§2)."""
EXPERIMENT_BRN_NS_M = 20.0
"""The experiments' reduced model: Brn, N s/m (§2)."""
EXPERIMENT_TAU_N_S = 0.05
"""The experiments' ``tau_n = Brn / kin = 20 / 400``, s (§2, ``config/dob_proposed.yaml``)."""

# --- §2.1 and §2.2 the analysis settings ----------------------------------------------------

STEP_TABLE_FQ_HZ = (1.0, 5.0, 15.0, 30.0)
"""Q cut-offs fQ of the step-characteristics analysis, Hz (§2.1)."""
STEP_TABLE_TAU_N_S = 0.0265
"""``tau_n`` of the paper's tabulated step analysis, s (§2.1)."""
STEP_TABLE_TABULATED_FQ_HZ = 15.0
"""The one Q cut-off fQ at which the paper tabulates its step analysis, Hz (§2.1)."""
SMALL_GAIN_FQ_HZ = 15.0
"""Q cut-off fQ of the small-gain check, Hz (§2.2)."""

# --- §4 the experiments ---------------------------------------------------------------------

STEP_TIME_S = 2.0
"""Time of the reference step along +x, s of simulated time (§4)."""
STEP_SLOW_M_S = 0.0393
"""Reference velocity of the slow step, m/s (§4)."""
STEP_FAST_M_S = 0.1185
"""Reference velocity of the fast step, m/s (§4)."""
STEP_SPEEDS_M_S = {'slow': STEP_SLOW_M_S, 'fast': STEP_FAST_M_S}
"""The two step speeds by the name the scripts and the tables use, m/s (§4)."""
EXPERIMENT_FQ_HZ = (7.5, 15.0)
"""Q cut-offs fQ of the step experiments, Hz (§4)."""
TAU_SWEEP_FQ_HZ = 7.5
"""Q cut-off fQ of the ``tau_n`` sweep, Hz (§4)."""
