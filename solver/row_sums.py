"""The fastmath flags of kernels whose inner loop sums over a neighbour row.

`reassoc` alone lets LLVM add a row's terms in another order, so that it
vectorises the sum; without it every add waits for the one before. On one
state of the default scene (10k particles, 2 threads, each kernel against its
copy without the flag, medians of 15 taken in turns) the force pass took 0.49
of its time, the density pass 0.65 and the cluster solve 0.71, with results
equal to float rounding; the other kernels gained nothing and keep strict
order. The flags that change NaN, infinity or division semantics stay off:
a NaN still reaches the step's finite checks."""
ROW_SUMS = {'reassoc'}
