/*
 * signals.h -- SprayerSignals.fmu's model: a scenario's time-varying plant inputs (F_d, T_d, spray) as a signal
 * source, so that an engine runs the whole scenario (steps, ramps, noise with its seed, the spray schedule).
 *
 * Each output is piecewise linear in time: from breakpoint i on, value_i + slope_i (t - time_i). The table is
 * generated from the scenario (cosim/sim/signal_source.py writes signals_table.c); the one committed here
 * holds every output at 0.
 */
#ifndef SPRAYER_SIGNALS_H
#define SPRAYER_SIGNALS_H

#define SIGNAL_OUTPUTS 3 /* F_d, T_d, spray */

typedef struct {
    const double *time, *value, *slope; /* breakpoints, ascending in time */
    int n;
} SignalTable;

typedef struct {
    int unused; /* the source keeps nothing between steps but its step count (its one state) */
} SignalWork;

extern const SignalTable signal_tables[SIGNAL_OUTPUTS];

/* output k at time t: the last breakpoint at or before t, or the first one's value before it */
double signal_value(int k, double t);

#endif /* SPRAYER_SIGNALS_H */
