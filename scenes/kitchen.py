"""Numbers of the shared kitchen (assets/kitchen.xml) that task code needs before compiling."""

TABLE_TOP_Z = 0.10
"""Height of the table top in the base frame [m] (kitchen.xml: table_top)."""
