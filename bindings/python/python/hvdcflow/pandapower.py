"""pandapower interop (filled in below)."""


def from_pandapower(net, **kwargs):
    raise NotImplementedError
