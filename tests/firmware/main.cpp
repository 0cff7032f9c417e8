// The Arduino core's main loop, on a host.
void setup();
void loop();
#include <unistd.h>

int main() {
  setup();
  for (;;) {
    loop();
    usleep(100);
  }
}
