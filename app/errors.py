"""One exception family for mm-lab, with messages that say what to do."""


class MMLabError(Exception):
    """Base class of every error mm-lab raises on purpose."""


class URDFError(MMLabError):
    """The robot description cannot be read or lacks what the paper's model needs."""


class SingularJacobianError(MMLabError):
    """The extended Jacobian J_e is (near) singular at the given pose."""


class ConfigError(MMLabError):
    """A scenario, gain or option value is invalid."""
