"""UTTOP, the route stage: waypoints between fixed hover points minimising f3."""

__all__: list[str] = []
