"""A lab on several processes behind one URL (`mm-lab serve --lab --processes N`): every core serves seats.

One interpreter sends every lab seat's scene (one core, the GIL: about 30 seats here,
benchmarks/bench_lab.py); N processes serve N times as many. Process 0 binds the lab's one URL and
starts the others; it imports `modes` (LabMode, the class roll) and nothing imports it but the server.

door.py      a page opened at the one URL is sent (307) to the process with the fewest seats
hall.py      Hall: one process's place (its desk, its lines to the others; process 0: the door, the siblings)
siblings.py  the other processes: spawned with the first one's settings, files and limits
peers.py     requests and replies between the processes (127.0.0.1, this run's key)
room.py      LocalRoom (what a process answers of its seats), RemoteRoom, RemoteSpot (a seat spotlit across)
"""
