#!/usr/bin/python3
"""Independent reference for examples/loop_algebra.deco: the PID loop of pid_error.deco
written with feedback(), and the plant behind a Pade dead time.

C(s) = Kp + Ki/s + Kd s/(Tf s + 1) = nC/dC with nC = (Kp Tf + Kd) s^2 + (Kp + Ki Tf) s + Ki,
dC = Tf s^2 + s; P(s) = 1.5/(4 s + 1) = nP/dP.  By hand, feedback(G, H) = G/(1 + G H):
  T = feedback(C P, 1) = nC nP / (dC dP + nC nP),
  S = feedback(1, C P) = dC dP / (dC dP + nC nP)   (biproper: S(inf) = 1),
  Pd = P q(-0.5 s) / q(0.5 s), the [6/6] Pade approximant of e^(-0.5 s) with
  q(x) = sum_k (12 - k)! 6! / (12! k! (6 - k)!) x^k (Golub and Van Loan, 9.3.1).
Primary: partial fractions of each over s (residues at 40 digits).
Cross-check: Talbot's numerical inverse Laplace transform of the same functions.
The method run: rk4, h = 1e-3; the realisation is a block-diagonal of companion forms
(an RK step is invariant under a change of state coordinates).  Writes
tests/golden/loop_algebra.ref.
"""
from refcommon import P, StepResponse, Step, LTI, companion, finish, matrix, pmul, padd, pval, mp

KP, KI, KD, TF = mp.mpf(2), mp.mpf(1), mp.mpf("0.5"), mp.mpf("0.05")
NC = [KP * TF + KD, KP + KI * TF, KI]
DC = [TF, mp.mpf(1), mp.mpf(0)]
NP, DP = P("1.5"), P(4, 1)
T_NUM = pmul(NC, NP)
S_NUM = pmul(DC, DP)
DEN = padd(S_NUM, T_NUM)


def pade(T, N):
    """[N/N] Pade of exp(-sT), descending coefficients (numerator, denominator)."""
    f = mp.factorial
    c = [f(2 * N - k) * f(N) / (f(2 * N) * f(k) * f(N - k)) * mp.mpf(T) ** k
         for k in range(N + 1)]
    num = [(-1) ** k * x for k, x in enumerate(c)]
    return list(reversed(num)), list(reversed(c))


QN, QD = pade("0.5", 6)
PD_NUM, PD_DEN = pmul(NP, QN), pmul(DP, QD)
FNS = [(T_NUM, DEN), (S_NUM, DEN), (PD_NUM, PD_DEN)]
T_END, DT_OUT, H = 20, "0.01", 1e-3
TIMES = ["0.5", "1", "2", "5", "10", "20"]


def talbot(t):
    # Talbot's contour at 60 digits: at the default 40 it agrees to 4e-23 only.
    with mp.workdps(60):
        t = mp.mpf(t)
        return [+mp.invertlaplace(lambda s, n=n, d=d: pval(n, s) / (pval(d, s) * s), t,
                                  method="talbot") for n, d in FNS]


def main():
    steps = [StepResponse(n, d) for n, d in FNS]
    parts = [companion(n, d) for n, d in FNS]
    sizes = [a.rows for a, _, _, _ in parts]
    N = sum(sizes)
    A, B, C, D = matrix(N, N), matrix(N, 1), matrix(3, N), matrix(3, 1)
    off = 0
    for i, (a, b, c, d) in enumerate(parts):
        k = a.rows
        for r in range(k):
            B[off + r, 0] = b[r, 0]
            C[i, off + r] = c[0, r]
            for q in range(k):
                A[off + r, off + q] = a[r, q]
        D[i, 0] = d[0, 0]
        off += k
    lti = LTI(A, B, C, D, None, [Step(1)])
    finish("loop_algebra", "ref_loop_algebra.py", ["y", "e", "yd"], T_END, DT_OUT, TIMES, lti,
           [("rk4", H)],
           ["T = nC nP/(dC dP + nC nP), S = dC dP/(dC dP + nC nP) by hand; Pd = P times the "
            "[6/6] Pade factor from the factorial formula; residues; cross-check: Talbot's "
            "numerical inverse Laplace transform"],
           exact_fn=lambda ts: [[y(t) for y in steps] for t in ts], check_fn=talbot)


if __name__ == "__main__":
    main()
