"""`pamjax calibrate` (filled in with the calibration)."""


def register(sub, common) -> None:
    pass
