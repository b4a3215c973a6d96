
// ---------------------------------------------------------------- goal
// a goal position part: a circle, or a closed polygon (on an edge, or odd ray crossings)
bool in_part(const int p, const double px, const double py) {
    bool inside = false;
    double x1, y1, x2, y2;
    int e;
    if (PART_KIND[p] == 2) return PART_CIRC[p][2] >= hypot(px - PART_CIRC[p][0], py - PART_CIRC[p][1]);
    for (e = PART_E0[p]; e < PART_E0[p] + PART_NE[p]; e++) {
        x1 = GEDGE[e][0]; y1 = GEDGE[e][1]; x2 = GEDGE[e][2]; y2 = GEDGE[e][3];
        if (orient_zero_on(x1, y1, x2, y2, px, py)) return true;
        if ((y1 > py) != (y2 > py)) {
            if (px < x1 + (py - y1) * (x2 - x1) / (y2 - y1)) inside = !inside;
        }
    }
    return inside;
}

// Goal.reached_many: some goal state's time interval, velocity, orientation and position all hold
bool goal_at(const int ts, const double x, const double y, const double th, const double v) {
    double diff;
    bool pos;
    int g, p;
    for (g = 0; g < NGOAL; g++) {
        if (GOAL_T[g][0] <= ts && ts <= GOAL_T[g][1]
            && (!GOAL_HAS_V[g] || (GOAL_V[g][0] <= v && v <= GOAL_V[g][1]))) {
            pos = true;
            if (GOAL_HAS_O[g]) {
                diff = fmod(th - GOAL_O[g][0], TWO_PI);
                diff = atan2(sin(diff), cos(diff));
                pos = GOAL_O[g][1] >= 0.0 && 0.0 <= diff && diff <= GOAL_O[g][1];
            }
            if (pos && GOAL_HAS_P[g]) {
                pos = false;
                for (p = GOAL_P0[g]; p < GOAL_P0[g] + GOAL_NP[g]; p++) {
                    if (!pos && in_part(p, x, y)) pos = true;
                }
            }
            if (pos) return true;
        }
    }
    return false;
}

// TimedGame.distance_to_goal: distance (m) from (x, y) to the union of the goal positions (0 inside)
double goal_distance(const double x, const double y) {
    bool inside = false;
    double best = DBL_MAX, x1, y1, x2, y2;
    int e;
    if (NAREA == 0) return 0.0;
    for (e = 0; e < NAREA; e++) {
        x1 = AREA[e][0]; y1 = AREA[e][1]; x2 = AREA[e][2]; y2 = AREA[e][3];
        if ((y1 > y) != (y2 > y)) {
            if (x < x1 + (y - y1) * (x2 - x1) / (y2 - y1)) inside = !inside;
        }
        best = fmin(best, pseg_d2(x, y, x1, y1, x2, y2));
    }
    if (inside) return 0.0;
    return sqrt(best);
}
