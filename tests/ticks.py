"""Tick records made up for tests of the trial log (a still arm, a neutral stick), and a
trial listener that keeps what a live session sends."""

from study.ticklog import decode_batch

CONTROL_DT_S = 0.01


def tick_records(n, first=0, **changes):
    """Records of ticks ``first`` to ``first + n - 1`` (every field a stored record has);
    ``changes`` maps a field to its n values."""
    base = {
        "axes": [0.0, 0.0, 0.0],
        "buttons": [],
        "present": True,
        "mode": "translation",
        "q": [0.0] * 7,
        "qd": [0.0] * 7,
        "gripper": 0.0,
        "gripper_command": 0.0,
        "pinch_pos": [0.5, 0.0, 0.4],
        "pinch_quat": [1.0, 0.0, 0.0, 0.0],
        "success": False,
        "progress": {},
    }
    return [
        base | {"tick": first + i, "t": (first + i) * CONTROL_DT_S} | {k: v[i] for k, v in changes.items()}
        for i in range(n)
    ]


class Collected:
    """A TrialListener that keeps what it is told: the session's batches and its end."""

    def __init__(self):
        self.batches, self.ended = [], None

    def on_ticks(self, batch):
        self.batches.append(batch)

    def on_trial_end(self, ended):
        self.ended = ended

    def records(self):
        return [record for batch in self.batches for record in decode_batch(batch.blob)]

    def events(self, kind):
        return [event for batch in self.batches for event in batch.events if event["kind"] == kind]
