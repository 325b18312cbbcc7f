"""Three busy processes for 15 minutes: the load beside the killed-subscriber runs."""

import multiprocessing
import time


def burn(seconds: float = 900.0) -> None:
    end = time.time() + seconds
    while time.time() < end:
        pass


if __name__ == '__main__':
    workers = [multiprocessing.Process(target=burn) for _ in range(3)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
