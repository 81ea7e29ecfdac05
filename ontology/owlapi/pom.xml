<?xml version="1.0" encoding="UTF-8"?>
<!-- The jars of the OWL 2 DL profile check (ontology/owl_profile.py, CheckProfile.java):
     the OWL API 4.5 (the line Protégé 5 is built on), HermiT for it and Protégé's catalog
     reader.  Nothing is built
     from here; `make setup` copies the jars into a cache with dependency:copy-dependencies. -->
<project xmlns="http://maven.apache.org/POM/4.0.0"
         xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
         xsi:schemaLocation="http://maven.apache.org/POM/4.0.0 http://maven.apache.org/xsd/maven-4.0.0.xsd">
  <modelVersion>4.0.0</modelVersion>
  <groupId>invalid.robohow</groupId>
  <artifactId>owl-profile-check</artifactId>
  <version>1</version>
  <packaging>pom</packaging>

  <properties>
    <project.build.sourceEncoding>UTF-8</project.build.sourceEncoding>
  </properties>

  <dependencies>
    <dependency>
      <groupId>net.sourceforge.owlapi</groupId>
      <artifactId>owlapi-distribution</artifactId>
      <version>4.5.29</version>
    </dependency>
    <!-- HermiT for OWL API 4 (it asks for OWL API 4.5.6; the nearer 4.5.29 above wins) -->
    <dependency>
      <groupId>net.sourceforge.owlapi</groupId>
      <artifactId>org.semanticweb.hermit</artifactId>
      <version>1.4.3.456</version>
    </dependency>
    <!-- Protégé's own reader of catalog-v001.xml (Protégé 5 ships 1.0.5).  It asks for
         OWL API 3 and log4j 1; the OWL API 4 above serves it, log4j's calls go to slf4j. -->
    <dependency>
      <groupId>edu.stanford.protege</groupId>
      <artifactId>org.protege.xmlcatalog</artifactId>
      <version>1.0.5</version>
      <exclusions>
        <exclusion>
          <groupId>net.sourceforge.owlapi</groupId>
          <artifactId>owlapi-osgidistribution</artifactId>
        </exclusion>
        <exclusion>
          <groupId>log4j</groupId>
          <artifactId>log4j</artifactId>
        </exclusion>
      </exclusions>
    </dependency>
    <dependency>
      <groupId>org.slf4j</groupId>
      <artifactId>log4j-over-slf4j</artifactId>
      <version>2.0.11</version>
    </dependency>
    <!-- silences the OWL API's logging (slf4j would warn about having no binding) -->
    <dependency>
      <groupId>org.slf4j</groupId>
      <artifactId>slf4j-nop</artifactId>
      <version>2.0.11</version>
    </dependency>
  </dependencies>

  <build>
    <plugins>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-dependency-plugin</artifactId>
        <version>3.6.1</version>
      </plugin>
    </plugins>
  </build>
</project>
