"""The key-frame queue and the paper's control loop (flows A, B and C)."""
from ctroad.playback.queue import KeyFrame, KeyFrameQueue
from ctroad.playback.loop import Flow, Playback, PlaybackStats, ShownFrame

__all__ = ["KeyFrame", "KeyFrameQueue", "Flow", "Playback", "PlaybackStats", "ShownFrame"]
