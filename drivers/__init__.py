"""Drivers that run a :class:`lexstack.Controller` on a real robot, at the robot's own clock.

Layering: a driver uses the runtime (the Controller is the one place a tick happens); nothing in
dsl/, compiler/ or runtime/ imports a driver. Each driver's vendor library is an optional extra
(``pip install 'lexstack[franka]'``).
"""
