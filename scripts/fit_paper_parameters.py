"""Re-derive the unstated parameters of the paper spacecraft from its frequency table.

The paper gives L = 24 ft, total mass 34.08 slug, inertia about the mass centre 264 slug ft^2
and the elastic frequencies 0.32, 1.8, 5.0, 9.8, 16.2, 24.2, 33.8 Hz.  With the hub taken
as a uniform disk (I_h = m_h r^2 / 2) and m_h = M - rho L, the frequencies alone fit equally
well anywhere along a valley in (r, rho) (scanned first); the inertia about the mass centre
then fixes the point.  Fits are least squares on log-frequencies (the table is rounded to
2-3 digits, so relative errors are the right measure).

    python scripts/fit_paper_parameters.py
"""

import numpy as np
import scipy.optimize

from mjslew.model.beam import HubBeam, modes
from mjslew.units import FT, LBF_FT2, SLUG, SLUG_FT2, SLUG_PER_FT

L = 24.0 * FT
M_TOT = 34.08 * SLUG
I_TOT = 264.0 * SLUG_FT2
TABLE = np.array([0.32, 1.8, 5.0, 9.8, 16.2, 24.2, 33.8])


def spacecraft(r, rho, EI):
    """Disk hub of radius r; m_h from the total mass; I_h = m_h r^2 / 2."""
    m_h = M_TOT - rho * L
    return HubBeam(r=r, m_h=m_h, I_h=0.5 * m_h * r**2, L=L, rho=rho, EI=EI)


def inertia_residual(r, rho):
    return spacecraft(r, rho, 1.0).I_cm - I_TOT


def rho_for(r):
    """The beam density that meets the inertia about the mass centre, for hub radius r."""
    return scipy.optimize.brentq(lambda rho: inertia_residual(r, rho), 1e-6, 0.999 * M_TOT / L)


def log_err(hb):
    return np.log(modes(hb, 7, 30).hz / TABLE)


def fit_frequencies_at(r, guess=(0.4, 300.0)):
    """(rho, EI) fitted to the table alone, hub radius held at r (warm-started from guess)."""
    sol = scipy.optimize.least_squares(
        lambda x: log_err(spacecraft(r, np.exp(x[0]), np.exp(x[1]))), np.log(guess))
    return np.exp(sol.x[0]), np.exp(sol.x[1]), sol.fun


def main():
    print("valley: (rho, EI) fitted to the frequency table alone, for each hub radius r")
    print(f"{'r ft':>6} {'rho slug/ft':>12} {'EI lb ft^2':>11} {'max |err| %':>11} {'I_C slug ft^2':>14}")
    guess = (0.4, 300.0)
    for r_ft in (3.487, 4.0, 5.0, 6.0, 7.0, 8.0, None, 3.0, 2.0, 1.0, 0.5, 0.0):
        if r_ft is None:                 # walk the valley both ways from the paper point
            guess = (0.4, 300.0)
            continue
        rho, EI, res = fit_frequencies_at(r_ft * FT, guess)
        guess = (rho, EI)
        hb = spacecraft(r_ft * FT, rho, EI)
        print(f"{r_ft:>6.3f} {rho / SLUG_PER_FT:>12.6f} {EI / LBF_FT2:>11.2f} "
              f"{100 * np.max(np.abs(res)):>11.3f} {hb.I_cm / SLUG_FT2:>14.2f}")
    print("\nthe frequencies cannot tell r from rho; the inertia about the mass centre (264 slug ft^2)")
    print("picks the point on the valley.  Fit (r, EI) with rho from the inertia constraint:")
    sol = scipy.optimize.least_squares(lambda x: log_err(spacecraft(x[0], rho_for(x[0]), np.exp(x[1]))),
                                       [3.0 * FT, np.log(300.0)], bounds=([0.5, 0.0], [2.0, 10.0]))
    r, EI = sol.x[0], np.exp(sol.x[1])
    hb = spacecraft(r, rho_for(r), EI)
    print(f"  r   = {r / FT:.4f} ft   rho = {hb.rho / SLUG_PER_FT:.6f} slug/ft   EI = {EI / LBF_FT2:.2f} lb ft^2")
    print(f"  m_h = {hb.m_h / SLUG:.4f} slug   I_h = {hb.I_h / SLUG_FT2:.2f} slug ft^2   "
          f"I_C = {hb.I_cm / SLUG_FT2:.3f} slug ft^2")
    hz = modes(hb, 7, 40).hz
    print("  mode  table Hz   fitted Hz   error %")
    for k, (t, f) in enumerate(zip(TABLE, hz), start=1):
        print(f"  {k:>4} {t:>9.2f} {f:>11.4f} {100 * (f / t - 1):>9.3f}")
    print("\nscenario 'paper' (r = 3.487 ft, rho = 0.00844 slug/ft, EI = 725.4 lb ft^2), errors %:")
    hb = HubBeam(r=3.487 * FT, m_h=33.878 * SLUG, I_h=206.0 * SLUG_FT2, L=L,
                 rho=0.00844 * SLUG_PER_FT, EI=725.4 * LBF_FT2)
    print("  ", np.round(100 * (modes(hb, 7, 40).hz / TABLE - 1), 3))


if __name__ == "__main__":
    main()
