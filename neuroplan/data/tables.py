"""In-memory views of the dataset tables (what readers return, what models consume)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Transition categories (FM/IM test table rows).
NO_OBSTACLE, NON_COLLIDING, COLLIDING = 0, 1, 2
CATEGORY_NAMES = {NO_OBSTACLE: "no_obstacle", NON_COLLIDING: "non_colliding", COLLIDING: "colliding"}


@dataclass(frozen=True)
class Transitions:
    """N transitions (s_t, a_t, s_{t+1})."""

    setup_id: np.ndarray  # (N,) int64; consecutive D1 transitions share it
    category: np.ndarray  # (N,) int8: NO_OBSTACLE / NON_COLLIDING / COLLIDING
    s: np.ndarray  # (N, 29) float64
    a: np.ndarray  # (N, 8) float64, commanded action (dtheta, dmgt)
    a_real: np.ndarray  # (N, 7) float64, realised theta_{t+1} - theta_t
    s_next: np.ndarray  # (N, 29) float64

    def __len__(self) -> int:
        return len(self.s)

    @property
    def collided(self) -> np.ndarray:
        """(N,) bool: the robot touched the obstacle during the step (the simulator's label: a
        transition is categorised COLLIDING exactly when its step collided)."""
        return np.asarray(self.category) == COLLIDING

    def subset(self, idx: np.ndarray) -> Transitions:
        return Transitions(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


@dataclass(frozen=True)
class Trajectories:
    """N expert trajectories of variable length L_i <= max_states."""

    traj_id: np.ndarray  # (N,) int64
    has_obstacle: np.ndarray  # (N,) bool
    states: list[np.ndarray]  # N arrays (L_i, 29); states[i][0] = s_0, states[i][-1] = s_T (attached)
    actions: list[np.ndarray]  # N arrays (L_i - 1, 8); the last action has dmgt = +1

    def __len__(self) -> int:
        return len(self.traj_id)

    def subset(self, idx: np.ndarray) -> Trajectories:
        idx = np.asarray(idx)
        return Trajectories(
            self.traj_id[idx],
            self.has_obstacle[idx],
            [self.states[i] for i in idx],
            [self.actions[i] for i in idx],
        )

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 29) start states s_0 and (N, 29) goal states s_T."""
        return np.stack([s[0] for s in self.states]), np.stack([s[-1] for s in self.states])
