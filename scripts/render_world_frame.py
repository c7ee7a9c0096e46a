"""Render one frame of the thesis's Table 1 world on the physics backend, with the subgoal
overlays (visible instances coloured by type, line-of-sight rays, the target's tile), for
the README: ``python scripts/render_world_frame.py [--out results/figures/world_frame.png]``.
"""

from __future__ import annotations

import argparse
import os
from functools import partial

import cv2

from tdrl_mj.render.overlay import OverlayPainter
from tdrl_mj.render.renderer import SceneRenderer
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.generate import named_layout

COMMAND = "python scripts/render_world_frame.py"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/figures/world_frame.png")
    args = parser.parse_args()
    layout = named_layout("thesis_table1")
    world = PhysicsWorld(layout)
    world.reset((15, 1))
    renderer = SceneRenderer(layout, width=640, height=480, preset="pretty",
                             physics=world.physics)
    painter = OverlayPainter(renderer.physics.model, layout, world.subgoals,
                             world.config.cell_size)
    frame = renderer.render_data(world.physics.data,
                                 partial(painter.paint, target_cell=(15, 8)))
    cv2.putText(frame, f"thesis Table 1 world, physics; made by: {COMMAND}", (8, 472),
                cv2.FONT_HERSHEY_SIMPLEX, 0.4, (40, 40, 40), 1, cv2.LINE_AA)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    cv2.imwrite(args.out, frame[:, :, ::-1])
    print(args.out)


if __name__ == "__main__":
    main()
