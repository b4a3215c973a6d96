// UnicycleDynamics.chord_bounds (geometry.chord.unicycle_chord_bound): the chord-deviation bound of the step
// from ego state s0 to s1 under action a, plus the rounding slack
double chord_bound(const int a, double &s0[NE], double &s1[NE]) {
    double v = fmax(fabs(s0[3]), fabs(s1[3]));
    double ac = fabs(INPUT[a][0]);
    double w = fabs(INPUT[a][1]);
    double m = sqrt(ac * ac + (v * w) * (v * w)) + CHORD_REACH * w * w;
    return m * (DT * DT / 8.0) + CHORD_SLACK;
}
