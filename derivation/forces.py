"""Every force, moment and kinematic relation of the paper, as named SymPy expressions.

Each :class:`Named` carries the paper's equation number, so the LaTeX printout, the
audit and the generated code all point back to the paper. Expressions may refer to
other named quantities through their symbols; :func:`resolve` substitutes them.

The readings of garbled or wrong printed equations (E1-E9) are those of MODEL.md.
Track curvature enters as ``kappa = 1/R`` wherever the paper writes ``1/R``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derivation.symbols import PARAM, TRUCKS, WHEELSETS, q, qd
from railhunt.model import creepfn

P = PARAM
mw, mt, mc = P["mw"], P["mt"], P["mc"]
Iwy = P["Iwy"]
r0, a, lam = P["r0"], P["a"], P["lam"]
b1, b2, b3, L1, L2, Lc = P["b1"], P["b2"], P["b3"], P["L1"], P["L2"], P["Lc"]
hT, hc = P["hT"], P["hc"]
Kpx, Kpy, Kpz, Cpx, Cpy, Cpz = (P[n] for n in ("Kpx", "Kpy", "Kpz", "Cpx", "Cpy", "Cpz"))
Ksx, Ksy, Ksz, Csx, Csy, Csz = (P[n] for n in ("Ksx", "Ksy", "Ksz", "Csx", "Csy", "Csz"))
f11, f12, f22, f33 = P["f11"], P["f12"], P["f22"], P["f33"]
W, mu, g = P["W"], P["mu"], P["g"]
kappa, phise, V = P["kappa"], P["phise"], P["V"]


@dataclass(frozen=True)
class Named:
    """A named quantity of the paper.

    Attributes:
        key: unique identifier, e.g. ``F_sy12`` (indices filled in).
        eq: the paper's equation number, e.g. ``"24"`` or ``"15a"``.
        latex: LaTeX of the quantity's symbol, e.g. ``F_{sy12}``.
        expr: its expression; may contain the symbols of other named quantities.
        note: the MODEL.md reading applied, if any (``"E3"``...).
    """

    key: str
    eq: str
    latex: str
    expr: sp.Expr
    note: str = ""

    @property
    def symbol(self) -> sp.Symbol:
        return sp.Symbol(self.key, real=True)


LIBRARY: dict[str, Named] = {}


def _add(key: str, eq: str, latex: str, expr: sp.Expr, note: str = "") -> sp.Symbol:
    if key in LIBRARY:
        raise ValueError(f"named quantity {key} defined twice")
    item = Named(key, eq, latex, sp.sympify(expr), note)
    LIBRARY[key] = item
    return item.symbol


def sym(key: str) -> sp.Symbol:
    return LIBRARY[key].symbol


def resolve(expr: sp.Expr, keep: frozenset[str] = frozenset()) -> sp.Expr:
    """Substitute named quantities into ``expr`` until none is left but ``keep``."""
    by_symbol = {item.symbol: item.expr for item in LIBRARY.values() if item.key not in keep}
    for _ in range(len(LIBRARY) + 1):
        found = expr.free_symbols & by_symbol.keys()
        if not found:
            return expr
        expr = expr.xreplace({s: by_symbol[s] for s in found})
    raise RuntimeError("cyclic definitions among named quantities")


def s_(j: int) -> int:
    """Sign factor ``s_j = (-1)^j`` of (24)."""
    return (-1) ** j


# --- Wheel-rail geometry (35), (20)-(23) -------------------------------------------

#: the external load; Section 2.3 states W = W_ext + m_w g
W_ext = _add("W_ext", "2.3", "W_{ext}", W - mw * g)
#: the equilibrium normal load of (20)-(22), twice N_kz: W_ext + m_w g + V^2 W_ext kappa phise / g
NORMAL_LOAD = W_ext + mw * g + V**2 * W_ext * kappa * phise / g

for i in TRUCKS:
    for j in WHEELSETS:
        ij = f"{i}{j}"
        y, yd = q(f"y_w{ij}"), qd(f"y_w{ij}")
        psi, psid = q(f"psi_w{ij}"), qd(f"psi_w{ij}")
        _add(f"phi_w{ij}", "35", rf"\phi_{{w{ij}}}", lam * y / a)
        # d phi_w / d y_w: the roll rate is phidot_w = phip_w * ydot_w
        _add(f"phip_w{ij}", "35", rf"\phi'_{{w{ij}}}", lam / a)
        _add(f"phidot_w{ij}", "35", rf"\dot{{\phi}}_{{w{ij}}}", sym(f"phip_w{ij}") * yd)
        _add(f"r_L{ij}", "35", rf"r_{{L{ij}}}", r0 + lam * y)
        _add(f"r_R{ij}", "35", rf"r_{{R{ij}}}", r0 - lam * y)
        _add(f"delta_L{ij}", "35", rf"\delta_{{L{ij}}}", lam)
        _add(f"delta_R{ij}", "35", rf"\delta_{{R{ij}}}", lam)
        rL, rR, phw, phwd = (sym(f"{n}{ij}") for n in ("r_L", "r_R", "phi_w", "phidot_w"))
        delta_L, delta_R = sym(f"delta_L{ij}"), sym(f"delta_R{ij}")

        _add(f"N_Lz{ij}", "20", rf"N_{{Lz{ij}}}", NORMAL_LOAD / 2)
        _add(f"N_Rz{ij}", "20", rf"N_{{Rz{ij}}}", NORMAL_LOAD / 2)
        _add(f"N_Ly{ij}", "21", rf"N_{{Ly{ij}}}", -sym(f"N_Lz{ij}") * (delta_L + phw))
        _add(f"N_Ry{ij}", "22", rf"N_{{Ry{ij}}}", sym(f"N_Rz{ij}") * (delta_R - phw))
        _add(f"R_Rx{ij}", "23a", rf"R_{{Rx{ij}}}", a * psi)
        _add(f"R_Ry{ij}", "23b", rf"R_{{Ry{ij}}}", -a + rR * phw)
        _add(f"R_Rz{ij}", "23c", rf"R_{{Rz{ij}}}", -a * phw - rR)
        _add(f"R_Lx{ij}", "23d", rf"R_{{Lx{ij}}}", -a * psi)
        _add(f"R_Ly{ij}", "23e", rf"R_{{Ly{ij}}}", a + rL * phw)
        _add(f"R_Lz{ij}", "23f", rf"R_{{Lz{ij}}}", a * phw - rL)

        # --- Kalker's linear creep forces and moments (15), (16); E2 for (16c) -------
        _add(f"Fs_Lx{ij}", "15a", rf"F^*_{{Lx{ij}}}",
             -f33 / V * (V * (1 + a * kappa - rL / r0) - a * psid))
        _add(f"Fs_Ly{ij}", "15b", rf"F^*_{{Ly{ij}}}",
             -f11 / V * (yd + rL * phwd - V * psi)
             - f12 / V * (psid - V * kappa - V / r0 * delta_L))
        _add(f"Ms_Lz{ij}", "15c", rf"M^*_{{Lz{ij}}}",
             f12 / V * (yd - V * psi + rL * phwd)
             - f22 / V * (psid - V * kappa - V / r0 * delta_L))
        _add(f"Fs_Rx{ij}", "16a", rf"F^*_{{Rx{ij}}}",
             -f33 / V * (V * (1 - a * kappa - rR / r0) + a * psid))
        _add(f"Fs_Ry{ij}", "16b", rf"F^*_{{Ry{ij}}}",
             -f11 / V * (yd + rR * phwd - V * psi)
             - f12 / V * (psid - V * kappa + V / r0 * delta_R))
        _add(f"Ms_Rz{ij}", "16c", rf"M^*_{{Rz{ij}}}",
             f12 / V * (yd - V * psi + rR * phwd)
             - f22 / V * (psid - V * kappa + V / r0 * delta_R), note="E2")

        # --- Small-angle creep forces (13), (14) and their saturation (12) ------------
        # used by the audit's re-derivation of (10)-(11); the model uses (36)-(37)
        FsLx, FsLy, FsRx, FsRy = (sym(f"Fs_{k}{ij}") for k in ("Lx", "Ly", "Rx", "Ry"))
        _add(f"F_Lx{ij}", "13a", rf"F_{{Lx{ij}}}", FsLx - FsLy * psi)
        _add(f"F_Ly{ij}", "13b", rf"F_{{Ly{ij}}}", FsLx * psi + FsLy)
        _add(f"M_Lz{ij}", "13c", rf"M_{{Lz{ij}}}", sym(f"Ms_Lz{ij}"))
        _add(f"F_Rx{ij}", "14a", rf"F_{{Rx{ij}}}", FsRx - FsRy * psi)
        _add(f"F_Ry{ij}", "14b", rf"F_{{Ry{ij}}}", FsRx * psi + FsRy)
        _add(f"M_Rz{ij}", "14c", rf"M_{{Rz{ij}}}", sym(f"Ms_Rz{ij}"))
        alpha_ij = sp.Symbol(f"alpha_{ij}", real=True)
        for k, eq in (("Lx", "12a"), ("Ly", "12b"), ("Rx", "12a"), ("Ry", "12b")):
            _add(f"Fnl_{k}{ij}", eq, rf"F^n_{{{k}{ij}}}", alpha_ij * sym(f"F_{k}{ij}"))
        for k in ("Lz", "Rz"):
            _add(f"Mnl_{k}{ij}", "12c", rf"M^n_{{{k}{ij}}}", alpha_ij * sym(f"M_{k}{ij}"))

        # --- Heuristic saturation (17)-(19); N = W/2 (Appendix A) --------------------
        for k in "LR":
            _add(f"Fn_{k}{ij}", "19", rf"\lVert F^*_{{{k}{ij}}} \rVert",
                 sp.sqrt(sym(f"Fs_{k}x{ij}") ** 2 + sym(f"Fs_{k}y{ij}") ** 2))
            _add(f"beta_{k}{ij}", "19", rf"\beta_{{{k}{ij}}}",
                 sym(f"Fn_{k}{ij}") / (mu * W / 2))
        _add(f"beta_{ij}", "18", rf"\beta_{{{ij}}}",
             (sym(f"beta_R{ij}") + sym(f"beta_L{ij}")) / 2)
        beta = sym(f"beta_{ij}")
        # (17): (1/beta)(beta - beta^2/3 + beta^3/27), written without the removable
        # 0/0 at beta = 0; it is continuous with a continuous derivative at beta = 3.
        _add(f"alpha_{ij}", "17", rf"\alpha_{{{ij}}}",
             sp.Piecewise((1 - beta / 3 + beta**2 / 27, beta <= 3), (1 / beta, True)))

# --- Suspension forces and moments (24)-(34) ---------------------------------------

for i in TRUCKS:
    yt, zt, pht, pst = (q(f"{n}_t{i}") for n in ("y", "z", "phi", "psi"))
    ytd, ztd, phtd, pstd = (qd(f"{n}_t{i}") for n in ("y", "z", "phi", "psi"))
    yc, zc, phc, psc = (q(f"{n}_c") for n in ("y", "z", "phi", "psi"))
    ycd, zcd, phcd, pscd = (qd(f"{n}_c") for n in ("y", "z", "phi", "psi"))
    for j in WHEELSETS:
        ij = f"{i}{j}"
        yw, ywd = q(f"y_w{ij}"), qd(f"y_w{ij}")
        psw, pswd = q(f"psi_w{ij}"), qd(f"psi_w{ij}")
        _add(f"F_sy{ij}", "24", rf"F_{{sy{ij}}}",
             -2 * Kpy * yw - s_(j) * 2 * Kpy * L1 * pst + 2 * Kpy * yt
             - 2 * Cpy * ywd - s_(j) * 2 * Cpy * L2 * pstd + 2 * Cpy * ytd
             + 2 * Kpy * hT * pht + 2 * Cpy * hT * phtd)
        _add(f"M_sz{ij}", "25", rf"M_{{sz{ij}}}",
             2 * Kpx * b1**2 * pst + 2 * Cpx * b1**2 * pstd
             - 2 * Kpx * b1**2 * psw - 2 * Cpx * b1**2 * pswd)
    yw_sum = q(f"y_w{i}1") + q(f"y_w{i}2")
    ywd_sum = qd(f"y_w{i}1") + qd(f"y_w{i}2")
    _add(f"F_syt{i}", "26", rf"F_{{syt{i}}}",
         2 * Kpy * yw_sum + 2 * Cpy * ywd_sum
         + (-4 * Kpy - 2 * Ksy) * yt + (-4 * Cpy - 2 * Csy) * ytd
         + 2 * Ksy * Lc * psc + 2 * Csy * Lc * pscd + 2 * Ksy * yc + 2 * Csy * ycd
         + 2 * Ksy * (hc - hT) * phc + 2 * Csy * (hc - hT) * phcd
         - 4 * Kpy * hT * pht - 4 * Cpy * hT * phtd, note="E3, E7")
    _add(f"F_szt{i}", "27", rf"F_{{szt{i}}}",
         2 * Ksz * zc + 2 * Csz * zcd - 2 * (Ksz + 2 * Kpz) * zt - 2 * (Csz + 2 * Cpz) * ztd)
    _add(f"M_sxt{i}", "28", rf"M_{{sxt{i}}}",
         2 * Ksz * b2**2 * phc + 2 * Csz * b3**2 * phcd
         - 2 * Ksz * b2**2 * pht - 2 * Csz * b3**2 * phtd
         + (2 * Kpy * hT + 2 * Kpz * b1**2 * (lam / a)) * yw_sum - 4 * Kpy * hT * yt
         + (2 * Cpy * hT + 2 * Cpz * b1**2 * (lam / a)) * ywd_sum - 4 * Cpy * hT * ytd
         - 4 * Kpy * hT**2 * pht - 4 * Cpy * hT**2 * phtd
         - 4 * Kpz * b1**2 * pht - 4 * Cpz * b1**2 * phtd, note="E3")
    yw1, yw2, ps1, ps2 = q(f"y_w{i}1"), q(f"y_w{i}2"), q(f"psi_w{i}1"), q(f"psi_w{i}2")
    yw1d, yw2d, ps1d, ps2d = qd(f"y_w{i}1"), qd(f"y_w{i}2"), qd(f"psi_w{i}1"), qd(f"psi_w{i}2")
    _add(f"M_szt{i}", "29", rf"M_{{szt{i}}}",
         (-4 * Kpy * L1**2 - 4 * Kpx * b1**2 - 2 * Ksx * b2**2) * pst
         + (-4 * Cpy * L2**2 - 4 * Cpx * b1**2 - 2 * Csx * b3**2) * pstd
         + 2 * Kpy * L1 * yw1 + 2 * Cpy * L2 * yw1d + 2 * Kpx * b1**2 * ps1
         + 2 * Cpx * b1**2 * ps1d
         - 2 * Kpy * L1 * yw2 - 2 * Cpy * L2 * yw2d + 2 * Kpx * b1**2 * ps2
         + 2 * Cpx * b1**2 * ps2d
         + 2 * Ksx * b2**2 * psc + 2 * Csx * b3**2 * pscd, note="E4")

_yc, _zc, _phc, _thc, _psc = (q(f"{n}_c") for n in ("y", "z", "phi", "theta", "psi"))
_ycd, _zcd, _phcd, _thcd, _pscd = (qd(f"{n}_c") for n in ("y", "z", "phi", "theta", "psi"))
_y1, _y2, _z1, _z2 = q("y_t1"), q("y_t2"), q("z_t1"), q("z_t2")
_y1d, _y2d, _z1d, _z2d = qd("y_t1"), qd("y_t2"), qd("z_t1"), qd("z_t2")
_ph1, _ph2, _ph1d, _ph2d = q("phi_t1"), q("phi_t2"), qd("phi_t1"), qd("phi_t2")
_ps1, _ps2, _ps1d, _ps2d = q("psi_t1"), q("psi_t2"), qd("psi_t1"), qd("psi_t2")
_hd = hc - hT

_add("F_syc", "30", "F_{syc}",
     -2 * Ksy * (2 * _yc - _y1 - _y2) - 4 * Ksy * _hd * _phc
     - 2 * Csy * (2 * _ycd - _y1d - _y2d) - 4 * Csy * _hd * _phcd, note="E5")
_add("F_szc", "31", "F_{szc}",
     -4 * Ksz * _zc - 4 * Csz * _zcd + 2 * Ksz * _z1 + 2 * Csz * _z1d
     + 2 * Ksz * _z2 + 2 * Csz * _z2d)
_add("M_sxc", "32", "M_{sxc}",
     2 * Ksz * b2**2 * _ph1 + 2 * Csz * b3**2 * _ph1d + 2 * Ksz * b2**2 * _ph2
     + 2 * Csz * b3**2 * _ph2d - 4 * Ksz * b2**2 * _phc - 4 * Csz * b3**2 * _phcd
     - 4 * Ksy * _hd * _yc - 4 * Csy * _hd * _ycd + 2 * Ksy * _hd * _y1 + 2 * Csy * _hd * _y1d
     + 2 * Ksy * _hd * _y2 + 2 * Csy * _hd * _y2d - 4 * Ksy * _hd**2 * _phc
     - 4 * Csy * _hd**2 * _phcd - 4 * Ksy * _hd * Lc * _psc - 4 * Csy * _hd * Lc * _pscd)
_add("M_syc", "33", "M_{syc}",
     -2 * Ksz * _z1 + 2 * Ksz * _z2 - 4 * Ksz * _thc * Lc
     - 2 * Csz * _z1d + 2 * Csz * _z2d - 4 * Csz * _thcd * Lc, note="E8")
_add("M_szc", "34", "M_{szc}",
     -4 * Ksy * _psc * Lc**2 - 4 * Csy * _pscd * Lc**2
     - 2 * Ksx * b2**2 * (2 * _psc - _ps1 - _ps2) - 2 * Csx * b3**2 * (2 * _pscd - _ps1d - _ps2d)
     - 2 * Ksy * Lc * (-_y1 - _y2) - 2 * Csy * Lc * (-_y1d - _y2d), note="E7")

# --- Flange contact: beyond the paper (MODEL.md, "Flange contact") ------------------
# The dead-band lateral spring of the bifurcation studies of railway bogies: a force on
# each wheelset's lateral equation, (36) or (38), and nowhere else. The clearance
# includes its boundary: at |y| = delta exactly the force and its derivative are those
# of the inside (0), so a state on the boundary is taken as still in tread contact.

#: the equation label of the flange terms (they have no number in the paper)
FLANGE_EQ = "flange"
Kr, delta = P["Kr"], P["delta"]
for i in TRUCKS:
    for j in WHEELSETS:
        ij = f"{i}{j}"
        y = q(f"y_w{ij}")
        _add(f"e_fl{ij}", FLANGE_EQ, rf"e_{{fl{ij}}}",
             sp.Piecewise((y - delta, y > delta), (y + delta, y < -delta), (0, True)))
        _add(f"F_fl{ij}", FLANGE_EQ, rf"F_{{fl{ij}}}", -Kr * sym(f"e_fl{ij}"))

# --- Polach's creep law: beyond the paper (docs/creep.md) ---------------------------
# Polach, "Creep forces in simulations of traction vehicles running on adhesion limit",
# Wear 258 (2005) 992-1000. Per wheel k, with Kalker's forces F*_kx, F*_ky of (15)-(16),
# their resultant F*_k (the norm of (19)), the wheel's normal load Q = N_kz of (20) and
# the friction coefficient mu_k:
#     eps_k = pi F*_k / (4 Q mu_k)
#     F_k   = (2 Q mu_k / pi) (kA eps_k / (1 + (kA eps_k)^2) + arctan(kS eps_k)),
# and the wheel's creep forces and spin moment are Kalker's times c_k = F_k / F*_k.
# The friction falls with the wheel's slip velocity w_k (m/s):
#     mu_k = mu ((1 - A) exp(-B w_k) + A),   A = mu_ratio, B = mu_decay,
# with w_k = V * sqrt(nu_x^2 + nu_y^2), nu_x and nu_y the longitudinal and lateral
# creepages of (15a)-(16b) (F*_x = -f33 nu_x, F*_y = -f11 nu_y - f12 (spin)); the spin
# creepage is not part of the slip velocity.

#: the equation label of Polach's law (it has no number in the paper)
POLACH_EQ = "polach"
kA, kS, mu_ratio, mu_decay = P["kA"], P["kS"], P["mu_ratio"], P["mu_decay"]
#: below z = (kS eps)^2 = this, H(z) = arctan(sqrt(z))/sqrt(z) and its derivatives are
#: summed as their series: the closed form is 0/0 at z = 0, and its n-th derivative
#: loses about z^-n of round-off near it (1e-12 relative for the third at the switch);
#: the kernels' run-time function (railhunt.model.creepfn) makes the same switch
POLACH_SERIES_BELOW = sp.nsimplify(creepfn.SERIES_BELOW)
#: terms of H's series kept (z^0 .. z^(N-1)): the first one left out is below 1e-17 of
#: the third derivative at the switch
POLACH_SERIES_TERMS = creepfn.SERIES_TERMS


def atan_ratio(n: int, z: sp.Expr) -> sp.Expr:
    """The n-th derivative of ``H(z) = arctan(sqrt(z)) / sqrt(z)`` (``H(0) = 1``), for
    ``z >= 0``: its series ``sum_m (-z)^m / (2m + 1)`` differentiated term by term (in
    Horner form) below :data:`POLACH_SERIES_BELOW`, the closed form above."""
    x = sp.Dummy("x")
    series = sp.Add(*[(-1) ** m * sp.ff(m, n) * x ** (m - n) / (2 * m + 1)
                      for m in range(n, POLACH_SERIES_TERMS)])
    closed = sp.diff(sp.atan(sp.sqrt(x)) / sp.sqrt(x), x, n)
    return sp.Piecewise((sp.horner(series, x).xreplace({x: z}), z < POLACH_SERIES_BELOW),
                        (closed.xreplace({x: z}), True))


class AtanRatio(sp.Function):
    """``AtanRatio(n, z)``: the n-th derivative of ``H(z) = arctan(sqrt(z)) / sqrt(z)``
    as the kernels take it, from one run-time function (printed as a call of
    ``railhunt.model.creepfn.atan_ratio``); :func:`atan_ratio` is its symbolic form
    (:meth:`explicit`), with the same switch to the series."""

    nargs = 2
    is_real = True

    def fdiff(self, argindex=2):
        if argindex != 2:
            raise sp.ArgumentIndexError(self, argindex)
        n, z = self.args
        return AtanRatio(n + 1, z)

    def explicit(self) -> sp.Expr:
        n, z = self.args
        return atan_ratio(int(n), z)


def polach_factor(s: sp.Expr, k_adhesion: sp.Expr = kA, k_slip: sp.Expr = kS) -> sp.Expr:
    """Polach's ``c = F / F*`` as a function of ``s = eps^2`` (dimensionless).

    ``c = (kA / (1 + kA^2 s) + arctan(kS sqrt(s)) / sqrt(s)) / 2
        = (kA / (1 + kA^2 s) + kS H(kS^2 s)) / 2``,
    analytic in ``s`` (``c`` is even in ``eps``) and free of the 0/0 at ``s = 0``
    (:func:`atan_ratio`); ``c(0) = (kA + kS) / 2``.
    """
    return (k_adhesion / (1 + k_adhesion**2 * s) + k_slip * atan_ratio(0, k_slip**2 * s)) / 2


for i in TRUCKS:
    for j in WHEELSETS:
        ij = f"{i}{j}"
        yd, psi, psid = qd(f"y_w{ij}"), q(f"psi_w{ij}"), qd(f"psi_w{ij}")
        phwd = sym(f"phidot_w{ij}")
        for k, side in (("L", 1), ("R", -1)):
            r_k = sym(f"r_{k}{ij}")
            # V nu_x and V nu_y of this wheel: the brackets of (15a)/(16a) and (15b)/(16b)
            _add(f"vx_{k}{ij}", POLACH_EQ, rf"v_{{x{k}{ij}}}",
                 V * (1 + side * a * kappa - r_k / r0) - side * a * psid)
            _add(f"vy_{k}{ij}", POLACH_EQ, rf"v_{{y{k}{ij}}}", yd + r_k * phwd - V * psi)
            _add(f"w_{k}{ij}", POLACH_EQ, rf"w_{{{k}{ij}}}",
                 sp.sqrt(sym(f"vx_{k}{ij}") ** 2 + sym(f"vy_{k}{ij}") ** 2))
            _add(f"mu_{k}{ij}", POLACH_EQ, rf"\mu_{{{k}{ij}}}",
                 mu * ((1 - mu_ratio) * sp.exp(-mu_decay * sym(f"w_{k}{ij}")) + mu_ratio))
            _add(f"eps_{k}{ij}", POLACH_EQ, rf"\varepsilon_{{{k}{ij}}}",
                 sp.pi * sym(f"Fn_{k}{ij}") / (4 * sym(f"N_{k}z{ij}") * sym(f"mu_{k}{ij}")))
            eps = sym(f"eps_{k}{ij}")
            # as Polach prints it (0/0 at eps = 0); the model uses polach_factor(eps^2)
            _add(f"c_{k}{ij}", POLACH_EQ, rf"c_{{{k}{ij}}}",
                 (kA / (1 + (kA * eps) ** 2) + sp.atan(kS * eps) / eps) / 2)

# --- Profile contact: beyond the paper (MODEL.md, "Profile contact") ----------------
# With real wheel and rail profiles the quantities (35) fixes become functions of each
# wheelset's lateral displacement y, computed from the profiles and the track setup
# (railhunt.wheelrail) and handed to the kernels as a table at run time: one generated
# model serves every profile. The kernels take each function's value and derivatives in
# y from the table (railhunt.model.contactfn), never a symbolic form of it.

#: the equation label of the profile contact terms (they have no number in the paper)
PROFILE_EQ = "profile"
#: the contact functions of a wheelset, in the order of the run-time table: the rolling
#: radii less r0 (m), the contact angles (rad) and the wheelset roll (rad)
PROFILE_FUNCTIONS = ("r_L", "r_R", "delta_L", "delta_R", "phi_w")
#: the highest derivative in y of a contact function any kernel takes from the table
#: (the trilinear form C of a term in phidot_w = phi_w'(y) ydot needs phi_w'''')
PROFILE_ORDER = 4


class ContactFunction(sp.Function):
    """``ContactFunction(k, n, y)``: the n-th derivative in ``y`` of the contact function
    ``PROFILE_FUNCTIONS[k]`` at the wheelset displacement ``y``, read from the run-time
    table (printed as a call of ``railhunt.model.contactfn.contact_function``)."""

    nargs = 3
    is_real = True
