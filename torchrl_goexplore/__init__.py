"""torchrl-goexplore: Go-Explore ("First return, then explore") as TorchRL parts."""

__version__ = "0.1.0"
