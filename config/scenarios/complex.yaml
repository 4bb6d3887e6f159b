# The complex exertion of SPEC §5: its three parts in order, each from rest.
# Phases: eccentric, concentric, isokinetic, isometric, step.
name: complex
description: The study's complex exertion (eccentric-concentric, isokinetic-isometric, step)
parts: [eccentric_concentric, isokinetic_isometric, step]
