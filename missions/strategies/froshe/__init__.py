"""FroShe (Frontier Shepherding): each module of the paper as its own unit."""
