"""The paper's Tables 2 and 3, as printed, for the reports that set ours beside them."""

# Table 2 and Table 3 of the paper (its "GFTSMC-GTFSMC" and "GFTSMC-SMC" columns): ITSE, IAE, ITAE.
PAPER_TABLE2 = {
    "gftsmc": {
        "theta": (0.000686, 0.05354, 0.01489),
        "x": (0.001383, 0.07725, 0.01114),
        "y": (0.01594, 0.2469, 0.03027),
    },
    "smc": {"theta": (0.007078, 0.05745, 0.02279), "x": (0.1022, 0.6755, 0.3016), "y": (0.1242, 0.7078, 0.3148)},
}
PAPER_TABLE3 = {
    "gftsmc": {"right": (0.1146, 0.2323, 1.712), "left": (0.1146, 0.2296, 1.712)},
    "smc": {"right": (4.081, 2.512, 12.53), "left": (4.06, 2.639, 12.53)},
}
INDEX_NAMES = ("ITSE", "IAE", "ITAE")
