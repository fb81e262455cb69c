"""Pure core: numpy and filterpy only; no sockets, threads, clocks or I/O."""
