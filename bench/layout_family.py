"""The family of a generated layout, as the daemon names it (server/results.cc LayoutFamily): shared by the
bench/*_table.py scripts."""


def family_of(layout):
    """FLAT-500003 -> FLAT-VAL, PROC-1000001 -> PROC-TEST, PROC-7 -> PROC; '' for any other layout."""
    prefix, _, seed = layout.rpartition('-')
    if prefix not in ('PROC', 'FLAT', 'ROOMS') or not seed.isdigit():
        return ''
    seed = int(seed)
    return prefix + ('-TEST' if seed >= 1000000 else '-VAL' if seed >= 500000 else '')
