// A consumer translation unit: the umbrella header alone, against include/ only.
#include <fdml/fdml.hpp>

int main() {
  fdml::LocalizeOptions o;
  return o.resolution > 0 ? 0 : 1;
}
