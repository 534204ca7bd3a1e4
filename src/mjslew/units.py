"""Unit conversions at the boundary (SI inside; the paper works in ft-slug-s)."""

__all__ = ["FT", "SLUG", "LBF", "SLUG_PER_FT", "LBF_FT2", "SLUG_FT2", "m_to_ft"]

FT = 0.3048                 # m per ft (exact)
LBF = 4.4482216152605       # N per lbf (exact by definition of the pound-force)
SLUG = LBF / FT             # kg per slug = lbf s^2 / ft = 14.5939029372...
SLUG_PER_FT = SLUG / FT     # kg/m per slug/ft
LBF_FT2 = LBF * FT**2       # N m^2 per lbf ft^2
SLUG_FT2 = SLUG * FT**2     # kg m^2 per slug ft^2


def m_to_ft(x):
    """Metres to feet (the paper's figures are in ft)."""
    return x / FT
