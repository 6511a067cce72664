"""
The exit status of every node executable.

Exit status (every node executable)
    0    done (or stopped by an external ``rclpy`` shutdown)
    1    failure (the node reports why in its log)
    2    bad arguments or parameters, or a refused request; nothing was done
    130  interrupted by SIGINT (Ctrl-C), 128 + 2
    143  stopped by SIGTERM, 128 + 15
"""
from __future__ import annotations


EXIT_DONE = 0


EXIT_FAILURE = 1


EXIT_USAGE = 2


EXIT_SIGNAL_BASE = 128


EXIT_CODES_HELP = ('exit status: 0 done; 1 failure; 2 bad arguments or parameters (nothing '
                   'was done); 130 interrupted by SIGINT (Ctrl-C); 143 stopped by SIGTERM. '
                   'On Ctrl-C or SIGTERM the node stops cleanly: open recordings are '
                   'finalised.')
