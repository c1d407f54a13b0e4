"""Typed records of the derived quantities: what each assignment of the derivation *is*.

Every intermediate the derivation assigns carries a :class:`Quantity`: its :class:`Kind`
(influence coefficient, reduction factor, reduced inertia, a runtime guard, ...), the
driver(s), body, coordinate or point it belongs to, the equation of the paper it
implements and its LaTeX. Consumers — the code generator's guards, ``evaluate``, the
notebooks, design — ask for quantities by record, never by parsing a name.

Equation numbers are those of Voloder & Kljuno (2018); ``docs/method.md`` restates them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = ["Kind", "Quantity", "GUARDS"]


class Kind(Enum):
    """The vocabulary of derived quantities: (readable name, LaTeX, equation, meaning).

    In the templates ``{d}`` is the driver, ``{r}`` the second driver, ``{b}`` the body,
    ``{c}`` the coordinate, ``{label}`` the point's label, ``{part}`` a component or index.
    """

    BLOCK_DET = ("Jd_det{part}", r"\det \Phi_{d,{part}}", "(5)-(7)",
                 "determinant of a block of the loop-closure Jacobian")
    BLOCK_INDICATOR = ("Jd_sing{part}", r"\sigma_{{part}}", "docs/method.md 10",
                       "squared singularity indicator det^2 / prod |column|^2 of a Jacobian block")
    BLOCK_INVERSE = ("Jd_inv{part}", r"1/\det \Phi_{d,{part}}", "(5)-(7)", "inverse determinant of a Jacobian block")
    INFLUENCE = ("K_{d}_{c}", r"\frac{\partial {c}}{\partial {qd}}", "(5)-(7)",
                 "influence coefficient of a dependent coordinate")
    SECOND_PARTIAL = ("H_{d}_{r}_{c}", r"\frac{\partial^2 {c}}{\partial {qd} \partial {qr}}",
                      "(8)-(11)", "second partial of a dependent coordinate, mixed terms included")
    PRIMARY_COORD_ACC = ("acc0_{c}", r"\ddot{{c}}^{\omega}", "(8)-(11)",
                         "acceleration of a dependent coordinate with the drivers' accelerations zero")
    NEWTON_STEP = ("newton_{c}", r"\Delta {c}", "Newton", "Newton correction of a dependent coordinate")
    COORD_RATE = ("d{label}", r"\dot{{c}}", "(5)", "rate of a dependent coordinate")
    BODY_INFLUENCE = ("Kb_{b}_{d}", r"\frac{\partial \theta_{{b}}}{\partial {qd}}", "(3)",
                      "angular influence coefficient of a body")
    REDUCTION_FACTOR = ("mu_{b}_{d}", r"\mu_{{b},{d}}", "(3), (24)", "reduction factor of a body")
    OMEGA = ("omega_{b}", r"\omega_{{b}}", "(2)", "angular velocity of a body")
    PRIMARY_EPS = ("eps0_{b}", r"\varepsilon^{\omega}_{{b}}", "(34)", "primary angular acceleration of a body")
    POINT_VELOCITY_COEFF = ("dr_{label}_{d}_{part}", r"\frac{\partial {part}_{{pt}}}{\partial {qd}}", "(25)",
                            "velocity coefficient of a point")
    POINT_PRIMARY_ACC = ("a0_{label}_{part}", r"a^{\omega}_{{pt},{part}}", "(34)", "primary acceleration of a point")
    SPAN_LENGTH = ("len_{label}", r"l_{{pt}}", "loads", "distance between the two ends of a spring or damper")
    SPRING_TENSION = ("tension_{label}", r"F_{{pt}}", "loads", "tension of a spring")
    DAMPER_FORCE = ("damping_{label}", r"F_{{pt}}", "loads", "force of a damper")
    RESIDUAL_NORM = ("resid2", r"\|\Phi\|^2", "loop closure", "sum of the squared loop-closure residuals")
    LENGTH_SCALE = ("length_scale", r"\ell", "loop closure", "length scale of the spec's geometry")
    MASS = ("M_{d}_{r}", r"M_{{d},{r}}", "(41)-(46)", "generalized mass matrix in driver coordinates")
    FORCE = ("Q_{d}", r"Q_{{d}}", "(32)-(33)", "generalized external force")
    INERTIAL_FORCE = ("Qin_{d}", r"Q^{in}_{{d}}", "(34), (46)", "generalized primary inertial force")
    KINETIC = ("kinetic", "T", "energy", "kinetic energy")
    POTENTIAL = ("potential", "V", "energy", "potential energy (gravity, springs)")
    POWER_NC = ("power_nc", r"P_{nc}", "energy", "power of the non-conservative loads")
    DRIVING_FORCE = ("tau_{d}", r"\tau_{{d}}", "(41)-(46)", "driving moment or force of a prescribed motion")
    JSTAR = ("Jstar_{d}", r"J^{*}_{{d}}", "(47)-(48)", "reduced moment of inertia")
    MEXT = ("Mext_{d}", r"M^{*}_{ext,{d}}", "(32)-(33)", "reduced moment of the external forces")
    MIN = ("Min_{d}", r"M^{*}_{in,\omega,{d}}", "(34), (46)", "reduced moment of the primary inertial forces")
    EPS53 = ("eps53_{d}", r"\varepsilon_{{d}}^{(53)}", "(53)", "driver acceleration by the decoupled eq. (53)")
    JMIX = ("Jmix_{d}_{r}", r"J^{*}_{{d},{r}}", "(49)", "mixed reduced moment of inertia")
    COUPLING = ("coupling_{d}_{r}", r"\kappa_{{d},{r}}", "(49)", "coupling ratio |M_qr| / sqrt(M_qq M_rr)")
    MASS_DET = ("acc_det", r"\det M", "(41)-(46)", "determinant of the mass matrix in driver coordinates")
    MASS_RDET = ("acc_rdet", r"\det \hat M", "(41)-(46)",
                 "determinant of the mass matrix equilibrated to a unit diagonal")
    MASS_INVERSE = ("acc_inv", r"1/\det M", "(41)-(46)", "inverse determinant of the mass matrix")
    ACC = ("dd{label}", r"\ddot{{c}}", "(41)-(46)", "exact acceleration of a driver")
    COORD_ACC = ("dd{label}", r"\ddot{{c}}", "(8)", "exact acceleration of a dependent coordinate")
    EPS = ("eps_{b}", r"\varepsilon_{{b}}", "(8)", "exact angular acceleration of a body")
    DYAD_P = ("dyad{part}", r"P_{{part}}", "docs/method.md 14", "a component of a dyad's known vector")
    DYAD_A = ("dyad{part}_A", r"A_{{part}}", "docs/method.md 14", "cosine coefficient of a dyad's equation")
    DYAD_B = ("dyad{part}_B", r"B_{{part}}", "docs/method.md 14", "sine coefficient of a dyad's equation")
    DYAD_C = ("dyad{part}_C", r"C_{{part}}", "docs/method.md 14", "right-hand side of a dyad's equation")
    DYAD_H2 = ("dyad{part}_h2", r"A_{{part}}^2 + B_{{part}}^2", "docs/method.md 14",
               "squared amplitude of a dyad's equation")
    DYAD_REACH = ("dyad{part}_reach", r"1 - C_{{part}}^2 / (A_{{part}}^2 + B_{{part}}^2)", "docs/method.md 14",
                  "reach of a dyad: negative where its links cannot close")
    DYAD_MARGIN = ("dyad{part}_margin", r"\sin \alpha_{{part}}", "docs/method.md 14",
                   "sine of a dyad's half-opening between its assembly branches (0 at a dead centre)")
    DYAD_BRANCH = ("dyad{part}_branch", r"\sigma_{{part}}", "docs/method.md 14",
                   "a number whose sign is a dyad's assembly branch, taken at the guess")
    DYAD_TURN = ("dyad{part}_turn", r"z_{{part}}", "docs/method.md 14",
                 "an angle reduced to half a turn each way: the sign of its sine")
    DYAD_ROOT = ("dyad{part}_root", r"\sigma_{{part}} \sqrt{A^2 + B^2 - C^2}", "docs/method.md 14",
                 "signed square root of a dyad's closed form")
    CLOSED_COS = ("{label}_cos", r"\cos {c}", "docs/method.md 14",
                  "cosine of a dependent angle by the closed form, without a call of cos")
    CLOSED_SIN = ("{label}_sin", r"\sin {c}", "docs/method.md 14",
                  "sine of a dependent angle by the closed form, without a call of sin")
    CLOSED_COORD = ("{label}_closed", r"{c}", "docs/method.md 14",
                    "a dependent coordinate by the closed-form position analysis")

    def __init__(self, name: str, latex: str, equation: str, meaning: str) -> None:
        self.request_template = name
        self.latex_template = latex
        self.equation = equation
        self.meaning = meaning


@dataclass(frozen=True)
class Quantity:
    """One assigned quantity. Equal records are the same quantity; the ``label`` is for
    display and takes no part in equality."""

    kind: Kind
    driver: str | None = None
    other: str | None = None  # the second driver of H, M, J*_{q,r}, coupling
    body: str | None = None
    coordinate: str | None = None  # a coordinate, by its spec name (the body or prismatic joint)
    point: tuple | None = None  # (body, local x, local y): points are keyed by body and coordinates
    # readable label: a point's, a span's, a coordinate's symbol (display only)
    label: str | None = field(default=None, compare=False)
    part: str | None = None  # a component ("x", "y") or a block index

    def _fields(self) -> dict[str, str]:
        return {"d": self.driver or "", "r": self.other or "", "b": self.body or "", "c": self.coordinate or "",
                "label": self.label or "", "part": self.part or ""}

    @property
    def request(self) -> str:
        """The readable name this quantity asks for (the name space may suffix it)."""
        return self.kind.request_template.format(**self._fields())

    @property
    def latex(self) -> str:
        """The quantity's LaTeX with the spec's names as labels."""
        return self.latex_with()

    def latex_with(self, bodies=None, drivers=None, coordinates=None, points=None) -> str:
        """The quantity's LaTeX with labels of one's own: ``bodies`` and ``drivers`` map a
        name to its label (a member number, a partial mechanism's numeral),
        ``coordinates`` a coordinate's spec name to its LaTeX (``\\varphi_3``), ``points``
        a point key to its label."""
        bodies, drivers, coordinates, points = bodies or {}, drivers or {}, coordinates or {}, points or {}

        def name(n):
            return r"\mathrm{" + _latex_name(n) + "}"

        def coord(n):
            return coordinates.get(n, "q_{" + name(n) + "}")

        fill = {
            "d": drivers.get(self.driver, name(self.driver or "")),
            "r": drivers.get(self.other, name(self.other or "")),
            "qd": coord(self.driver or ""), "qr": coord(self.other or ""),
            "b": bodies.get(self.body, name(self.body or "")),
            "c": coord(self.coordinate or ""),
            "pt": points.get(self.point, name(self.label or "")),
            "label": name(self.label or ""), "part": self.part or "",
        }
        text = self.kind.latex_template
        for key in ("qd", "qr", "label", "part", "pt", "d", "r", "b", "c"):
            text = text.replace("{" + key + "}", fill[key])
        return text

    @property
    def equation(self) -> str:
        return self.kind.equation


def _latex_name(name: str) -> str:
    return name.replace("_", r"\_")


#: The guards of generated code: a quantity of the first kind, when needed, brings in the
#: checks of the second kind (of the same driver, for ``EPS53`` -> ``JSTAR``).
GUARDS = {
    Kind.BLOCK_INVERSE: Kind.BLOCK_INDICATOR,
    Kind.MASS_INVERSE: Kind.MASS_RDET,
    Kind.EPS53: Kind.JSTAR,
    Kind.DYAD_H2: Kind.DYAD_REACH,
    Kind.DYAD_ROOT: Kind.DYAD_MARGIN,
}
