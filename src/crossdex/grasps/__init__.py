"""Scripted grasps through the env's own action path (:mod:`crossdex.grasps.scripted`), the start states captured
from them (:mod:`crossdex.grasps.capture`) and what holds the object in one world (:mod:`crossdex.grasps.contacts`)."""
