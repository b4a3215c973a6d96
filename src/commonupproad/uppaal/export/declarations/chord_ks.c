// KSDynamics.chord_bounds (geometry.chord.ks_chord_bound): the chord-deviation bound of the step from ego
// state s0 to s1 under action a, plus the rounding and RK4 slack
double chord_bound(const int a, double &s0[NE], double &s1[NE]) {
    double v = fmax(fabs(s0[3]), fabs(s1[3]));
    double td = tan(fmax(fabs(s0[2]), fabs(s1[2])));
    double sec2 = 1.0 + td * td;
    double ac = fabs(INPUT[a][1]);
    double yaw = v * td / KS_LWB;
    double yacc = (ac * td + v * fabs(INPUT[a][0]) * sec2) / KS_LWB;
    double m = sqrt(ac * ac + (v * yaw) * (v * yaw)) + CHORD_REACH * (yacc + yaw * yaw);
    return m * (DT * DT / 8.0) + CHORD_SLACK;
}
