"""Equations of motion of the 21-DOF model and its 20, 14 and 6-DOF reductions.

The 21-DOF model is assembled from the named forces and moments of
:mod:`derivation.forces`: trucks (1)-(4), car body (5)-(9), wheelsets (36)-(37) with
nonlinear creep or (38)-(39) with linear creep (``alpha = 1``). Every reduced model is
obtained from it by substitution: the removed coordinates and their rates are set to
zero and their equations dropped (MODEL.md, "Coordinates"). With Polach's creep law the
wheelset equations are (36)-(37) with each wheel's Kalker forces scaled by its own factor
``c_k`` (:func:`polach_wheelset_motions`).

:func:`build_model` hands the lowering step a frozen :class:`ModelDescription`.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation import forces as F
from derivation.forces import LIBRARY, resolve, sym
from derivation.params import KERNEL_PARAMS
from derivation.symbols import COORD, COORDINATES_21, PARAM, TRUCKS, WHEELSETS, q, qd, qdd

P = PARAM
DOFS = (6, 14, 20, 21)
#: "linear": Kalker's forces (38)-(39); "nonlinear": the heuristic saturation (17)-(19)
#: of (36)-(37); "polach": Polach's law per wheel (derivation.forces, docs/creep.md)
CREEPS = ("linear", "nonlinear", "polach")
#: "paper": the printed suspension forces (24)-(34); "consistent": the same model with
#: suspension forces from potential energy and dissipation (derivation.consistent)
EQUATIONS = ("paper", "consistent")
#: "tread": the paper's tread contact only; "flange": with the dead-band lateral flange
#: force of each wheelset (MODEL.md, "Beyond the paper: flange contact"); "profile": the
#: contact functions of real wheel and rail profiles in place of (35), from a table at
#: run time (MODEL.md, "Beyond the paper: profile contact"). A generated module carries
#: every contact law: the laws of (35) in one set of kernels that take the law's index in
#: :data:`CONE_CONTACTS` (``LAW``) as an argument, with a thin entry point per law; the
#: profile law in kernels of its own (a model that does not use it compiles none of it).
CONTACTS = ("tread", "flange", "profile")
#: the laws on the paper's conical geometry (35), chosen at run time by ``LAW``
CONE_CONTACTS = ("tread", "flange")
#: the contact law of a generated kernel: ``CONE_CONTACTS.index(contact)`` (an argument of the
#: kernel, not a parameter: it selects terms, nothing is differentiated with respect to it)
LAW = sp.Symbol("law", integer=True)
#: 1 where the law has the dead-band flange force, 0 where it has not
FLANGE_SWITCH = sp.Symbol("c_fl", real=True)

_REMOVED_14 = {"z_t1", "phi_t1", "z_t2", "phi_t2", "z_c", "phi_c"}

#: The coordinates of each model, in the 21-DOF state order.
MODEL_COORDINATES: dict[int, tuple[str, ...]] = {
    21: COORDINATES_21,
    20: tuple(c for c in COORDINATES_21 if c != "theta_c"),
    14: tuple(c for c in COORDINATES_21 if c != "theta_c" and c not in _REMOVED_14),
    6: ("y_w11", "psi_w11", "y_w12", "psi_w12", "y_t1", "psi_t1"),
}


@dataclass(frozen=True)
class Motion:
    """One equation of motion as the paper prints it.

    Attributes:
        coord: the coordinate whose acceleration it determines.
        eq: the paper's equation number.
        lhs, rhs: the two sides; the left contains the acceleration symbol linearly,
            the right may contain symbols of named forces and of ``alpha_ij``.
        note: the MODEL.md reading applied, if any.
    """

    coord: str
    eq: str
    lhs: sp.Expr
    rhs: sp.Expr
    note: str = ""

    def acceleration(self) -> sp.Expr:
        """The acceleration solved from ``lhs = rhs`` (it enters linearly)."""
        acc = qdd(self.coord)
        expr = self.lhs - self.rhs
        coeff = sp.diff(expr, acc)
        return -expr.xreplace({acc: 0}) / coeff


def _body_motions() -> list[Motion]:
    V, kappa, phise, g = P["V"], P["kappa"], P["phise"], P["g"]
    mt, mc = P["mt"], P["mc"]
    lateral = V**2 * kappa / g - phise
    vertical = 1 + V**2 * kappa / g * phise
    out = []
    for i in TRUCKS:
        out += [
            Motion(f"y_t{i}", "1", mt * qdd(f"y_t{i}"), sym(f"F_syt{i}") + lateral * mt * g),
            Motion(f"z_t{i}", "2", mt * qdd(f"z_t{i}"), sym(f"F_szt{i}") - vertical * mt * g),
            Motion(f"phi_t{i}", "3", P["Itx"] * qdd(f"phi_t{i}"), sym(f"M_sxt{i}")),
            Motion(f"psi_t{i}", "4", P["Itz"] * qdd(f"psi_t{i}"), sym(f"M_szt{i}"), "E1"),
        ]
    out += [
        Motion("y_c", "5", mc * qdd("y_c"), sym("F_syc") + lateral * mc * g),
        Motion("z_c", "6", mc * qdd("z_c"), sym("F_szc") - vertical * mc * g),
        Motion("phi_c", "7", P["Icx"] * qdd("phi_c"), sym("M_sxc")),
        Motion("theta_c", "8", P["Icy"] * qdd("theta_c"), sym("M_syc"), "E8"),
        Motion("psi_c", "9", P["Icz"] * qdd("psi_c"), sym("M_szc")),
    ]
    return out


def alpha_symbol(i: int, j: int) -> sp.Symbol:
    return sym(f"alpha_{i}{j}")


def _wheelset_motions(i: int, j: int, alpha: sp.Expr, eqs: tuple[str, str]) -> list[Motion]:
    """(36)-(37) with saturation ``alpha``; with ``alpha = 1`` they are (38)-(39)."""
    V, kappa, phise, g = P["V"], P["kappa"], P["phise"], P["g"]
    mw, r0, a, lam = P["mw"], P["r0"], P["a"], P["lam"]
    f11, f12, f22, f33 = P["f11"], P["f12"], P["f22"], P["f33"]
    W_ext = F.W_ext
    ij = f"{i}{j}"
    y, yd, psi, psid = q(f"y_w{ij}"), qd(f"y_w{ij}"), q(f"psi_w{ij}"), qd(f"psi_w{ij}")
    load = F.NORMAL_LOAD
    lateral = Motion(
        f"y_w{ij}", eqs[0], mw * (qdd(f"y_w{ij}") - V**2 * kappa),
        -2 * alpha * f11 / V * (yd - V * psi) - 2 * alpha * f12 / V * (psid - V * kappa)
        - 2 * r0 * alpha * f11 / V * (lam / a) * yd - load * (lam / a) * y
        - (W_ext + mw * g) * phise + V**2 * W_ext * kappa / g + sym(f"F_sy{ij}"))
    yaw = Motion(
        f"psi_w{ij}", eqs[1], P["Iwz"] * qdd(f"psi_w{ij}"),
        -2 * a * lam * alpha * f33 / r0 * y + 2 * alpha * f12 / V * yd
        - (P["Iwy"] * V / r0 - 2 * r0 * alpha * f12 / V) * (lam / a) * yd
        - 2 * alpha * f12 * psi + load * a * lam * psi + sym(f"M_sz{ij}")
        - (2 * a**2 * alpha * f33 / V + 2 * alpha * f22 / V) * psid
        + 2 * alpha * kappa * (a**2 * f33 + f22))
    return [lateral, yaw]


def creep_terms(i: int, j: int, c_left: sp.Expr, c_right: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """The lateral creep force and the yaw creep moment on wheelset ij with the Kalker
    forces and moments of its left wheel scaled by ``c_left`` and of its right wheel by
    ``c_right``: ``c_L F*_Ly + c_R F*_Ry`` and
    ``-a (c_L F*_Lx - c_R F*_Rx) + c_L M*_Lz + c_R M*_Rz``.

    With ``c_left = c_right = alpha`` these are exactly the alpha-terms of (36)-(37)
    (given r_L + r_R = 2 r0 and delta_L = delta_R of (35)).
    """
    ij = f"{i}{j}"
    a = P["a"]
    FLx, FLy, FRx, FRy = (sym(f"Fs_{k}{ij}") for k in ("Lx", "Ly", "Rx", "Ry"))
    MLz, MRz = sym(f"Ms_Lz{ij}"), sym(f"Ms_Rz{ij}")
    return (c_left * FLy + c_right * FRy,
            -a * (c_left * FLx - c_right * FRx) + c_left * MLz + c_right * MRz)


def general_wheelset_motions(i: int, j: int, creep: str) -> list[Motion]:
    """(36)-(37) (or (38)-(39) with linear creep) as the profile contact needs them
    (MODEL.md, "Profile contact"): the creep terms of :func:`creep_terms` from each
    wheel's Kalker forces, the lateral force and yaw moment of the normal forces
    (``G_lat_ij``, ``G_yaw_ij``) and the gyroscopic moment ``-I_wy (V/r0) phidot_w``.

    With the contact functions of (35) and their small-angle forms this is the paper's
    pair exactly (the creep terms reduce to the alpha-terms of (36)-(37), the normal
    forces to ``-load (lam/a) y`` and ``load a lam psi``); the profile law uses it with
    ``G_lat``, ``G_yaw`` and the geometry of :func:`_geometry`.
    """
    V, kappa, phise, g, mw = P["V"], P["kappa"], P["phise"], P["g"], P["mw"]
    ij = f"{i}{j}"
    if creep == "polach":
        c_left, c_right, eqs = sym(f"c_L{ij}"), sym(f"c_R{ij}"), ("36", "37")
    elif creep == "nonlinear":
        c_left = c_right = alpha_symbol(i, j)
        eqs = ("36", "37")
    else:
        c_left, c_right, eqs = sp.Integer(1), sp.Integer(1), ("38", "39")
    force, moment = creep_terms(i, j, c_left, c_right)
    g_lat, g_yaw = (sp.Symbol(f"G_{k}{ij}", real=True) for k in ("lat", "yaw"))
    lateral = Motion(
        f"y_w{ij}", eqs[0], mw * (qdd(f"y_w{ij}") - V**2 * kappa),
        force + g_lat - (F.W_ext + mw * g) * phise + V**2 * F.W_ext * kappa / g
        + sym(f"F_sy{ij}"), F.PROFILE_EQ)
    yaw = Motion(
        f"psi_w{ij}", eqs[1], P["Iwz"] * qdd(f"psi_w{ij}"),
        moment + g_yaw - P["Iwy"] * V / P["r0"] * sym(f"phidot_w{ij}") + sym(f"M_sz{ij}"),
        F.PROFILE_EQ)
    return [lateral, yaw]


def polach_wheelset_motions(i: int, j: int) -> list[Motion]:
    """(36)-(37) with Polach's law: the creep terms of the wheelset, with each wheel's
    Kalker forces scaled by its own factor ``c_k = F_k / F*_k`` (:func:`creep_terms`)."""
    ij = f"{i}{j}"
    lateral, yaw = _wheelset_motions(i, j, sp.Integer(0), ("36", "37"))  # without creep
    force, moment = creep_terms(i, j, sym(f"c_L{ij}"), sym(f"c_R{ij}"))
    return [Motion(lateral.coord, lateral.eq, lateral.lhs, lateral.rhs + force, "polach"),
            Motion(yaw.coord, yaw.eq, yaw.lhs, yaw.rhs + moment, "polach")]


def motions(creep: str, equations: str = "paper",
            contact: str | None = "tread") -> dict[str, Motion]:
    """Every equation of motion of the 21-DOF model, by coordinate.

    With ``equations="consistent"`` each printed suspension force or moment is replaced
    by the generalised force of :mod:`derivation.consistent` on the same coordinate.
    With ``contact="flange"`` the flange force ``F_fl_ij`` of each wheelset is added to
    its lateral equation, (36) or (38), and nowhere else; with ``contact=None`` (the laws
    of (35), chosen at run time) it is added times :data:`FLANGE_SWITCH`. With
    ``contact="profile"`` the wheelset equations take the profile's geometry
    (:func:`general_wheelset_motions`, and the roll of (28) or of the energy).
    """
    _check_creep(creep)
    if equations not in EQUATIONS:
        raise ValueError(f"unknown equation set {equations!r}; choose from {EQUATIONS}")
    if contact is not None:
        _check_contact(contact)
    out: dict[str, Motion] = {}
    general = contact == "profile"
    for i in TRUCKS:
        for j in WHEELSETS:
            if general:
                pair = general_wheelset_motions(i, j, creep)
            elif creep == "nonlinear":
                pair = _wheelset_motions(i, j, alpha_symbol(i, j), ("36", "37"))
            elif creep == "polach":
                pair = polach_wheelset_motions(i, j)
            else:
                pair = _wheelset_motions(i, j, sp.Integer(1), ("38", "39"))
            if contact in (None, "flange"):
                force = sym(f"F_fl{i}{j}")
                lat = pair[0]
                pair[0] = Motion(lat.coord, lat.eq, lat.lhs,
                                 lat.rhs + (force if contact else FLANGE_SWITCH * force),
                                 "flange")
            out.update({m.coord: m for m in pair})
    out.update({m.coord: m for m in _body_motions()})
    if equations == "consistent":
        from derivation.consistent import SUSPENSION_OF, generalized_forces
        # with the profile's roll the wheelset roll stays a function of y (chain rule)
        Q = generalized_forces(raw=general)
        swap = {sym(SUSPENSION_OF[c]): Q[c] for c in COORDINATES_21}
        out = {c: Motion(m.coord, m.eq, m.lhs, m.rhs.xreplace(swap), "consistent")
               for c, m in out.items()}
    elif general:
        # (28) prints the wheelset roll of the primary vertical suspension as (lam/a) y:
        # with the profile's roll phi_w(y) it is the roll itself
        for i in TRUCKS:
            m = out[f"phi_t{i}"]
            out[m.coord] = Motion(m.coord, m.eq, m.lhs, m.rhs + _roll_correction(i), m.note)
    return {c: out[c] for c in COORDINATES_21}


@dataclass(frozen=True)
class Intermediate:
    """A named intermediate quantity evaluated before the outputs of a kernel.

    Attributes:
        symbol: the symbol standing for it in later expressions.
        expr: its definition in states, parameters and earlier intermediates.
        partials: if given, the derivative rule used instead of differentiating
            ``expr``: total derivative = sum of ``partials[s] * d(s)``.
        eq: the paper's equation number.
    """

    symbol: sp.Symbol
    expr: sp.Expr
    eq: str
    partials: tuple[tuple[sp.Symbol, sp.Expr], ...] | None = None


@dataclass(frozen=True)
class ModelDescription:
    """What the model builder hands to the lowering step.

    Attributes:
        name: module name, e.g. ``dof20_nonlinear`` or ``dof20_nonlinear_consistent``.
        dof, creep, equations, contact: which model; ``contact`` None for the laws of
            (35), chosen at run time by :data:`LAW` (the generated modules' form, beside
            the ``profile`` model, lowered on its own into the same module).
        states: state symbols ``x = [q; qdot]``.
        params: kernel parameter symbols, in kernel order.
        intermediates: ordered intermediate definitions.
        residual: ``f(x)``, one expression per state.
        residual_eqs: the paper equation each residual row comes from.
        creep_outputs: ``beta_ij`` of each wheelset, for the validity checks.
        creep_names: their names.
        norm_outputs: the norm (19) of the Kalker forces of each wheel, where the
            model is not differentiable if it is zero.
        norm_names: their names.
    """

    name: str
    dof: int
    creep: str
    equations: str
    contact: str | None
    states: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    intermediates: tuple[Intermediate, ...]
    residual: tuple[sp.Expr, ...]
    residual_eqs: tuple[str, ...]
    creep_outputs: tuple[sp.Expr, ...]
    creep_names: tuple[str, ...]
    norm_outputs: tuple[sp.Expr, ...]
    norm_names: tuple[str, ...]

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def contacts(self) -> tuple[str, ...]:
        """The contact laws the model carries, in the order of their :data:`LAW` index."""
        return CONE_CONTACTS if self.contact is None else (self.contact,)

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        """Symbols that are neither states nor parameters: the law, where it is chosen at
        run time."""
        return (LAW,) if self.contact is None else ()

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def expanded(self, exprs) -> list[sp.Expr]:
        """``exprs`` with every intermediate substituted (states and parameters only;
        the run-time function of Polach's law by its symbolic form)."""
        out = list(exprs)
        for item in reversed(self.intermediates):
            out = [e.xreplace({item.symbol: item.expr}) for e in out]
        return [e.replace(lambda a: isinstance(a, F.AtanRatio), lambda a: a.explicit())
                for e in out]


def _roll_correction(i: int) -> sp.Expr:
    """What (28) lacks on truck i where the roll is the profile's: ``2 b1^2 (Kpz (phi_w -
    lam y / a) + Cpz (phidot_w - lam ydot / a))`` summed over its wheelsets (0 for the
    roll of (35))."""
    lam, a, b1 = P["lam"], P["a"], P["b1"]
    total = sp.Integer(0)
    for j in WHEELSETS:
        ij = f"{i}{j}"
        total += 2 * b1**2 * (P["Kpz"] * (sym(f"phi_w{ij}") - lam * q(f"y_w{ij}") / a)
                              + P["Cpz"] * (sym(f"phidot_w{ij}") - lam * qd(f"y_w{ij}") / a))
    return total


def _check_contact(contact: str) -> None:
    if contact not in CONTACTS:
        raise ValueError(f"unknown contact {contact!r}; choose from {', '.join(CONTACTS)}")


def _check_creep(creep: str) -> None:
    if creep not in CREEPS:
        raise ValueError(f"unknown creep model {creep!r}; choose from {', '.join(CREEPS)}")


def wheelsets_of(dof: int) -> list[tuple[int, int]]:
    coords = MODEL_COORDINATES[dof]
    return [(i, j) for i in TRUCKS for j in WHEELSETS if f"y_w{i}{j}" in coords]


def _geometry_of(ij: str, contact: str | None):
    """The substitution that makes a Kalker force or creepage of wheelset ij take its
    geometry from the profile's (:func:`_geometry`): ``r_k -> r0 + dr_k``,
    ``delta_k -> sdelta_k`` (the spin's sin(delta)), the roll rate kept as its
    intermediate; None for the laws of (35) (fully resolved)."""
    if contact != "profile":
        return None
    r0 = P["r0"]
    return {sym(f"r_L{ij}"): r0 + sp.Symbol(f"dr_L{ij}", real=True),
            sym(f"r_R{ij}"): r0 + sp.Symbol(f"dr_R{ij}", real=True),
            sym(f"delta_L{ij}"): sp.Symbol(f"sdelta_L{ij}", real=True),
            sym(f"delta_R{ij}"): sp.Symbol(f"sdelta_R{ij}", real=True)}


def _resolved(key: str, ij: str, contact: str | None) -> sp.Expr:
    """The named quantity ``key`` of wheelset ij in states, parameters and the geometry
    intermediates of its contact law (:func:`_geometry_of`), expanded."""
    sub = _geometry_of(ij, contact)
    if sub is None:
        return sp.expand(resolve(sym(key)))
    return sp.expand(resolve(resolve(sym(key), frozenset(
        [f"r_L{ij}", f"r_R{ij}", f"delta_L{ij}", f"delta_R{ij}", f"phidot_w{ij}"])).xreplace(sub),
        frozenset([f"phidot_w{ij}"])))


def _geometry(i: int, j: int) -> list[Intermediate]:
    """The profile contact's geometry of wheelset ij: the table's functions
    (:func:`_table_intermediates`) and from them

    - ``dr_k = r_k - r0``, ``sdelta_k = sin(delta_k)`` (the spin term), ``phi_w``,
      ``phip_w = dphi_w/dy``, ``phidot_w = phip_w ydot``;
    - ``tan_L = tan(delta_L + phi_w)``, ``tan_R = tan(delta_R - phi_w)`` and the normal
      forces' lateral force ``G_lat = -N_z (tan_L - tan_R)`` and yaw moment
      ``G_yaw = N_z a psi (tan_L + tan_R)`` (MODEL.md).
    """
    ij = f"{i}{j}"
    a = P["a"]
    yd, psi = qd(f"y_w{ij}"), q(f"psi_w{ij}")
    T = {fn: [table_symbol(fn, n, ij) for n in range(F.PROFILE_ORDER + 1)]
         for fn in F.PROFILE_FUNCTIONS}
    R = lambda name: sp.Symbol(f"{name}{ij}", real=True)  # noqa: E731
    nz = resolve(F.NORMAL_LOAD / 2)
    phw, phip, phid = sym(f"phi_w{ij}"), sym(f"phip_w{ij}"), sym(f"phidot_w{ij}")
    tl, tr = R("tan_L"), R("tan_R")
    items = _table_intermediates(i, j)
    items += [
        Intermediate(R("dr_L"), T["r_L"][0], F.PROFILE_EQ),
        Intermediate(R("dr_R"), T["r_R"][0], F.PROFILE_EQ),
        Intermediate(R("sdelta_L"), sp.sin(T["delta_L"][0]), F.PROFILE_EQ),
        Intermediate(R("sdelta_R"), sp.sin(T["delta_R"][0]), F.PROFILE_EQ),
        Intermediate(phw, T["phi_w"][0], F.PROFILE_EQ),
        Intermediate(phip, T["phi_w"][1], F.PROFILE_EQ),
        Intermediate(phid, phip * yd, F.PROFILE_EQ),
        Intermediate(tl, sp.tan(T["delta_L"][0] + phw), F.PROFILE_EQ),
        Intermediate(tr, sp.tan(T["delta_R"][0] - phw), F.PROFILE_EQ),
        Intermediate(R("G_lat"), -nz * (tl - tr), F.PROFILE_EQ),
        Intermediate(R("G_yaw"), nz * a * psi * (tl + tr), F.PROFILE_EQ),
    ]
    return items


def table_symbol(fn: str, n: int, ij: str) -> sp.Symbol:
    """``T_<fn><n>_<ij>``: the n-th derivative in y of contact function ``fn`` of
    wheelset ij, from the table."""
    return sp.Symbol(f"T_{fn}{n}_{ij}", real=True)


def _table_intermediates(i: int, j: int) -> list[Intermediate]:
    """The contact functions of wheelset ij and their derivatives in y up to
    :data:`~derivation.forces.PROFILE_ORDER`, each read from the table
    (:class:`~derivation.forces.ContactFunction`) with the rule ``d T_n / dy = T_(n+1)``
    (the next one beyond is named ``..._not_formed`` and defined nowhere: a kernel that
    needed it would fail to compile, naming it)."""
    ij = f"{i}{j}"
    y = q(f"y_w{ij}")
    items = []
    for k, fn in enumerate(F.PROFILE_FUNCTIONS):
        names = [table_symbol(fn, n, ij) for n in range(F.PROFILE_ORDER + 1)]
        names.append(sp.Symbol(f"T_{fn}{F.PROFILE_ORDER + 1}_{ij}_not_formed", real=True))
        for n in range(F.PROFILE_ORDER + 1):
            value = F.ContactFunction(sp.Integer(k), sp.Integer(n), y)
            items.append(Intermediate(names[n], value, F.PROFILE_EQ,
                                      partials=((y, names[n + 1]),)))
    return items


def _creep_intermediates(i: int, j: int, contact: str | None = "tread") -> list[Intermediate]:
    """Kalker forces, their norms, beta (18)-(19) and alpha (17) of wheelset ij.

    Each non-smooth function is one named intermediate whose derivative is itself
    named, so every derivative kernel evaluates each branch once per wheel:
    ``Fn_inv`` (the reciprocal of the norm, 0 where the norm is 0) and the
    derivatives ``alpha_d1..alpha_d3`` of alpha in beta.
    """
    ij = f"{i}{j}"
    items = []
    general = contact == "profile"
    keys = [f"Fs_Lx{ij}", f"Fs_Ly{ij}", f"Fs_Rx{ij}", f"Fs_Ry{ij}"]
    for key in keys + ([f"Ms_Lz{ij}", f"Ms_Rz{ij}"] if general else []):
        # expanded: 1 + a kappa - r_L/r0 cancels exactly to a kappa - lam y/r0 (to
        # a kappa - dr_L/r0 with the profile's geometry)
        items.append(Intermediate(sym(key), _resolved(key, ij, contact), LIBRARY[key].eq))
    for k in "LR":
        fx, fy, norm = sym(f"Fs_{k}x{ij}"), sym(f"Fs_{k}y{ij}"), sym(f"Fn_{k}{ij}")
        inv = sp.Symbol(f"Fn_inv_{k}{ij}", real=True)
        # d|F| = (Fx dFx + Fy dFy) / |F|, taken as 0 where |F| = 0 (a subgradient):
        # the norm is not differentiable there and the kernel must not return NaN.
        # With d(1/|F|) = -(1/|F|)^2 d|F|, every higher derivative is 0 there too.
        items.append(Intermediate(norm, sp.sqrt(fx**2 + fy**2), "19",
                                  partials=((fx, fx * inv), (fy, fy * inv))))
        items.append(Intermediate(inv, sp.Piecewise((1 / norm, norm > 0), (0, True)), "19",
                                  partials=((norm, -inv**2),)))
    keep = frozenset({f"Fn_L{ij}", f"Fn_R{ij}"})
    beta = sym(f"beta_{ij}")
    items.append(Intermediate(beta, resolve(beta, keep), "18"))
    alpha = LIBRARY[f"alpha_{ij}"].expr
    names = [alpha_symbol(i, j)] + [sp.Symbol(f"alpha_d{n}_{ij}", real=True) for n in (1, 2, 3)]
    for n, name in enumerate(names):
        # d^n alpha / d beta^n; the last is differentiated from its expression if needed
        rule = ((beta, names[n + 1]),) if n + 1 < len(names) else None
        items.append(Intermediate(name, sp.diff(alpha, beta, n), "17", partials=rule))
    return items


def _polach_intermediates(i: int, j: int, contact: str | None = "tread") -> list[Intermediate]:
    """Polach's law on the two wheels of wheelset ij (derivation.forces, docs/creep.md).

    Kept from :func:`_creep_intermediates`: the Kalker forces, their norms and beta (18)
    (the ``beta`` kernel and the saturation flag); alpha is not used. Added per wheel:
    the spin moment, the slip velocity ``w`` (a norm: its derivative is taken as 0 where
    it is 0, as for (19)), the friction ``mu_k``, ``s = eps^2``, ``z = kS^2 s`` and the
    factor ``c`` as a function of ``s`` and ``H(z)`` (analytic in the Kalker forces: no
    norm of them is differentiated, and ``c`` is exact at ``F* = 0``).
    """
    ij = f"{i}{j}"
    items = [m for m in _creep_intermediates(i, j, contact)
             if not m.symbol.name.startswith("alpha")]
    if contact != "profile":  # the general form has them already
        for key in (f"Ms_Lz{ij}", f"Ms_Rz{ij}"):
            items.append(Intermediate(sym(key), _resolved(key, ij, contact), LIBRARY[key].eq))
    load = resolve(F.NORMAL_LOAD / 2)  # Q = N_kz of (20), both wheels alike
    for k in "LR":
        vx, vy, w = sym(f"vx_{k}{ij}"), sym(f"vy_{k}{ij}"), sym(f"w_{k}{ij}")
        winv = sp.Symbol(f"w_inv_{k}{ij}", real=True)
        fx, fy = sym(f"Fs_{k}x{ij}"), sym(f"Fs_{k}y{ij}")
        mu_k = sym(f"mu_{k}{ij}")
        for v in (vx, vy):
            items.append(Intermediate(v, _resolved(v.name, ij, contact), F.POLACH_EQ))
        # dw = (vx dvx + vy dvy) / w, taken as 0 at w = 0 (a subgradient), as for (19)
        items.append(Intermediate(w, sp.sqrt(vx**2 + vy**2), F.POLACH_EQ,
                                  partials=((vx, vx * winv), (vy, vy * winv))))
        items.append(Intermediate(winv, sp.Piecewise((1 / w, w > 0), (0, True)),
                                  F.POLACH_EQ, partials=((w, -winv**2),)))
        items.append(Intermediate(mu_k, LIBRARY[f"mu_{k}{ij}"].expr, F.POLACH_EQ))
        s_k = sp.Symbol(f"s_{k}{ij}", real=True)
        items.append(Intermediate(s_k, (sp.pi / (4 * load * mu_k)) ** 2 * (fx**2 + fy**2),
                                  F.POLACH_EQ))
        # c = (kA / (1 + kA^2 s) + kS H(kS^2 s)) / 2: derivation.forces.polach_factor
        z_k = sp.Symbol(f"z_{k}{ij}", real=True)
        items.append(Intermediate(z_k, P["kS"] ** 2 * s_k, F.POLACH_EQ))
        items += _atan_ratio_chain(z_k, f"{k}{ij}")
        h0 = sp.Symbol(f"h0_{k}{ij}", real=True)
        items.append(Intermediate(sym(f"c_{k}{ij}"),
                                  (P["kA"] / (1 + P["kA"] ** 2 * s_k) + P["kS"] * h0) / 2,
                                  F.POLACH_EQ))
    return items


def _atan_ratio_chain(z: sp.Symbol, tag: str) -> list[Intermediate]:
    """``H(z) = arctan(sqrt(z)) / sqrt(z)`` and its first three derivatives in ``z``
    (:class:`derivation.forces.AtanRatio`: calls of one run-time function, whose
    symbolic form is :func:`derivation.forces.atan_ratio`), as ``h0_<tag> .. h3_<tag>``
    with the rule ``d h_n / dz = h_(n+1)``, so the lowering never differentiates them.

    The kernels need at most the third derivative (the trilinear form C); the fourth is
    named ``h4_<tag>_not_formed`` and defined nowhere: a kernel that needed it would fail
    to compile, naming it, rather than run wrong.
    """
    names = [sp.Symbol(f"h{n}_{tag}", real=True) for n in range(4)]
    names.append(sp.Symbol(f"h4_{tag}_not_formed", real=True))
    return [Intermediate(names[n], F.AtanRatio(sp.Integer(n), z), F.POLACH_EQ,
                         partials=((z, names[n + 1]),)) for n in range(4)]


def _flange_intermediates(i: int, j: int) -> list[Intermediate]:
    """The penetration ``e_fl_ij`` of wheelset ij beyond the flange clearance (0 inside),
    with its exact piecewise derivatives: ``de/dy = H`` (1 beyond the clearance, 0
    inside) and ``de/ddelta = -D`` (D = +1 beyond +delta, -1 beyond -delta, 0 inside).
    H and D are piecewise constant (their derivatives are 0), so every higher
    derivative of the force is 0 on both sides. At ``|y| = delta`` exactly the inside
    branch holds (the conditions are strict): force, H and D are 0 there."""
    ij = f"{i}{j}"
    y, delta = q(f"y_w{ij}"), P["delta"]
    pen = LIBRARY[f"e_fl{ij}"]
    H = sp.Symbol(f"H_fl{ij}", real=True)
    D = sp.Symbol(f"D_fl{ij}", real=True)
    one, zero = sp.Integer(1), sp.Integer(0)
    return [
        Intermediate(H, sp.Piecewise((one, y > delta), (one, y < -delta), (zero, True)),
                     pen.eq, partials=()),
        Intermediate(D, sp.Piecewise((one, y > delta), (-one, y < -delta), (zero, True)),
                     pen.eq, partials=()),
        Intermediate(pen.symbol, pen.expr, pen.eq, partials=((y, H), (delta, -D))),
    ]


def _law_intermediates() -> list[Intermediate]:
    """The switches of the contact law chosen at run time: piecewise constant in the law,
    which is not differentiated (their derivatives are 0)."""
    flange = CONE_CONTACTS.index("flange")
    return [Intermediate(FLANGE_SWITCH, sp.Piecewise((sp.Integer(1), sp.Eq(LAW, flange)),
                                                     (sp.Integer(0), True)),
                         "flange", partials=())]


def _polach_kept(creep: str, contact: str | None = "tread") -> list[str]:
    """The named quantities Polach's wheelset equations (and, with the profile's
    geometry, every creep law's) keep as intermediates."""
    general = contact == "profile"
    if creep != "polach" and not general:
        return []
    kept = [f"{name}{k}{c}{i}{j}" for i in TRUCKS for j in WHEELSETS for k in "LR"
            for name, c in (("c_", ""), ("Fs_", "x"), ("Fs_", "y"), ("Ms_", "z"))
            if name != "c_" or creep == "polach"]
    if general:
        kept += [f"{name}{i}{j}" for i in TRUCKS for j in WHEELSETS
                 for name in ("phi_w", "phip_w", "phidot_w")]
    return kept


def module_name(dof: int, creep: str, equations: str = "paper",
                contact: str | None = None) -> str:
    """``dof20_nonlinear``, ``dof6_linear_consistent``: the generated module of a model
    (every contact law; with a ``contact`` other than tread, its name is appended, as for
    a model of that law alone)."""
    return (f"dof{dof}_{creep}" + ("" if equations == "paper" else f"_{equations}")
            + ("" if contact in (None, "tread") else f"_{contact}"))


def build_model(dof: int, creep: str, equations: str = "paper",
                contact: str | None = "tread") -> ModelDescription:
    """Assemble the ``dof``-DOF model with ``creep`` creep from the 21-DOF equations.

    ``contact`` is one law ("tread", "flange", "profile"), or None for the laws of (35)
    chosen at run time by :data:`LAW`. ``make generate`` lowers None and "profile" into
    one module per size, creep model and equation set; the tread and flange models are
    the references the tests compare with.

    Raises:
        ValueError: for an unknown ``dof``, ``creep``, ``equations`` or ``contact``.
    """
    if dof not in MODEL_COORDINATES:
        raise ValueError(f"unknown model size {dof}; choose from {DOFS}")
    _check_creep(creep)
    coords = MODEL_COORDINATES[dof]
    removed = [c for c in COORDINATES_21 if c not in coords]
    zero = {s: sp.Integer(0) for c in removed for s in (q(c), qd(c))}
    all_motions = motions(creep, equations, contact)
    keep = frozenset([f"alpha_{i}{j}" for i in TRUCKS for j in WHEELSETS]
                     + [f"e_fl{i}{j}" for i in TRUCKS for j in WHEELSETS]
                     + _polach_kept(creep, contact))

    accelerations, eqs = [], []
    for c in coords:
        m = all_motions[c]
        accelerations.append(resolve(m.acceleration(), keep).xreplace(zero))
        eqs.append(m.eq)
    residual = tuple([qd(c) for c in coords] + accelerations)
    residual_eqs = tuple(["rate"] * len(coords) + eqs)

    intermediates: list[Intermediate] = _law_intermediates() if contact is None else []
    for i, j in wheelsets_of(dof):
        if contact == "profile":
            intermediates += _geometry(i, j)
        intermediates += (_polach_intermediates(i, j, contact) if creep == "polach"
                          else _creep_intermediates(i, j, contact))
        if contact in (None, "flange"):
            intermediates += _flange_intermediates(i, j)
    creep_outputs = tuple(sym(f"beta_{i}{j}") for i, j in wheelsets_of(dof))
    # Polach: the slip velocities, where the friction law is not differentiable
    norm_names = tuple(f"{'w_' if creep == 'polach' else 'Fn_'}{k}{i}{j}"
                       for i, j in wheelsets_of(dof) for k in "LR")
    return ModelDescription(
        name=module_name(dof, creep, equations, contact), dof=dof, creep=creep,
        equations=equations, contact=contact,
        states=tuple([q(c) for c in coords] + [qd(c) for c in coords]),
        params=tuple(P[p.name] for p in KERNEL_PARAMS),
        intermediates=tuple(intermediates), residual=residual, residual_eqs=residual_eqs,
        creep_outputs=creep_outputs,
        creep_names=tuple(f"beta_{i}{j}" for i, j in wheelsets_of(dof)),
        norm_outputs=tuple(sym(name) for name in norm_names), norm_names=norm_names,
    )


def coordinate_latex(name: str) -> str:
    return COORD[name].latex
